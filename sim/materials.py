"""Wall, slab and floor losses (dB) per material and frequency; Wi-Fi channels to MHz.

    material_loss_db("PLASTER", 2462.0)              # 3.1 dB for one plasterboard wall
    slab_loss_db(["GLASS", "AIR", "GLASS"], [0.005] * 3, 2462.0)   # a double-glazed window
    floor_loss_db(n_floors=1)                         # 18.3 dB (COST 231 multi-wall)
    channel_frequency_mhz("ieee80211b", 11)          # 2462.0

Sources (the values are nominal, for one typical wall of the material):

* Per-wall losses at 2.4 GHz follow the multi-wall model of COST 231 (Final
  Report, ch. 4.7: light wall ~3.4 dB, heavy wall ~6.9 dB, floor 18.3 dB) and
  the measured ranges summarised in ITU-R P.1238 and P.2040 (plasterboard
  ~3 dB, brick 6-10, concrete 10-20, glass 2-3 per pane, wood ~3, metal is
  opaque). The table ``NOMINAL_LOSS_DB_2G4`` picks one value inside each range.
* Frequency scaling follows ITU-R P.2040 (Table 3): a material's conductivity
  grows as ``sigma = c f^d`` (f in GHz), and its specific attenuation
  ``1636 sigma / sqrt(eps')`` dB/m with it, so ``L(f) = L(2.4 GHz) (f/2400)^d``
  (valid 1-10 GHz). ``d`` per material is ``FREQUENCY_EXPONENT``.
* A material the table does not know is estimated from its PyLayers
  ``epr``/``sigma`` and the slab thickness with the same P.2040 low-loss
  formula, plus 1 dB of interface loss, clipped to [0.5, 40] dB.

The thicknesses in the PyLayers files are schematic (a 5 cm brick wall), so
known materials use the nominal per-wall value, not thickness x attenuation.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

# Nominal loss (dB) of one wall made of the material, at 2.4 GHz. Keys are
# upper-case material names as PyLayers spells them in matDB.ini.
NOMINAL_LOSS_DB_2G4: dict[str, float] = {
    "AIR": 0.0,
    "PLASTER": 3.0,            # plasterboard / gypsum partition (COST 231 light wall 3.4)
    "PLATRE-57GHZ": 3.0,
    "BRICK": 8.0,              # brick wall, 6-10 dB
    "CONCRETE": 12.0,          # plain concrete wall, 10-20 dB
    "CONCRETE_TC1_METIS": 12.0,
    "WALL_TC2_METIS": 12.0,
    "CONCRETE_IC1004": 12.0,
    "STONE": 12.0,
    "REINFORCED_CONCRETE": 16.0,
    "GLASS": 2.0,              # per pane; a double-glazed window has two
    "WOOD": 3.0,               # wooden door or panel
    "WOOD_TC1_METIS": 2.0,     # 19 mm office partition
    "METAL": 30.0,             # effectively opaque; the loss of leaking around it
    "ABSORBENT": 30.0,         # an RF absorber: opaque
    "SEA_WATER": 30.0,
    "WET_EARTH_IC1004": 30.0,
}

# ITU-R P.2040 Table 3 conductivity exponents d (sigma = c f^d, f in GHz).
FREQUENCY_EXPONENT: dict[str, float] = {
    "PLASTER": 0.7076, "PLATRE-57GHZ": 0.7076,               # plasterboard
    "BRICK": 0.0,                                            # brick: d = 0
    "CONCRETE": 0.8095, "CONCRETE_TC1_METIS": 0.8095, "WALL_TC2_METIS": 0.8095,
    "CONCRETE_IC1004": 0.8095, "STONE": 0.8095, "REINFORCED_CONCRETE": 0.8095,
    "GLASS": 1.1925,
    "WOOD": 1.0718, "WOOD_TC1_METIS": 1.0718,
}

OPENING_MATERIALS = frozenset({"AIR"})
REFERENCE_FREQUENCY_MHZ = 2400.0

# COST 231 multi-wall model, floors: L = n^((n + 2)/(n + 1) - b) * L_f.
COST231_FLOOR_LOSS_DB = 18.3
COST231_FLOOR_B = 0.46


def material_loss_db(
    material: str,
    frequency_mhz: float | np.ndarray,
    *,
    epr: complex | None = None,
    sigma: float | None = None,
    thickness_m: float | None = None,
) -> np.ndarray:
    """Loss in dB of one wall of ``material`` at ``frequency_mhz`` (array in, array out).

    Unknown materials need ``epr``, ``sigma`` (S/m) and ``thickness_m`` for the
    P.2040 estimate; without them a ``KeyError`` names the material.
    """
    f = np.asarray(frequency_mhz, dtype=np.float64)
    if not np.all(f > 0):
        raise ValueError(f"frequency_mhz == {frequency_mhz!r}, must be > 0")
    key = material.upper()
    if key in NOMINAL_LOSS_DB_2G4:
        d = FREQUENCY_EXPONENT.get(key, 0.0)
        out: np.ndarray = NOMINAL_LOSS_DB_2G4[key] * (f / REFERENCE_FREQUENCY_MHZ) ** d
        return out
    if epr is None or sigma is None or thickness_m is None:
        raise KeyError(f"material {material!r} is not in the loss table and has no epr/sigma")
    eps_r = max(float(np.real(epr)), 1.0)
    # Effective conductivity: the given sigma plus the loss of Im(epr), at f.
    omega_eps0 = 2.0 * np.pi * f * 1e6 * 8.854187817e-12
    sigma_eff = float(sigma) + omega_eps0 * abs(float(np.imag(epr)))
    # P.2040 low-loss specific attenuation (dB/m) times thickness, + 1 dB interfaces.
    loss = 1636.0 * sigma_eff / np.sqrt(eps_r) * float(thickness_m) + (0.0 if eps_r <= 1.0 else 1.0)
    out = np.clip(loss, 0.0 if eps_r <= 1.0 and sigma_eff == 0.0 else 0.5, 40.0)
    return out


def is_opening(materials: Sequence[str]) -> bool:
    """A slab is an opening (a door gap, a hole) when every layer is air."""
    return len(materials) > 0 and all(m.upper() in OPENING_MATERIALS for m in materials)


def slab_loss_db(
    materials: Sequence[str],
    thicknesses_m: Sequence[float],
    frequency_mhz: float | np.ndarray,
    *,
    properties: dict[str, tuple[complex, float]] | None = None,
) -> np.ndarray:
    """Loss of a multi-layer slab: the sum of its layers' losses (air layers add 0).

    ``properties`` maps material name -> (epr, sigma) for the P.2040 fallback.
    """
    total = np.zeros_like(np.asarray(frequency_mhz, dtype=np.float64))
    props = {k.upper(): v for k, v in (properties or {}).items()}
    for name, thick in zip(materials, thicknesses_m, strict=True):
        epr, sig = props.get(name.upper(), (None, None))
        total = total + material_loss_db(name, frequency_mhz, epr=epr, sigma=sig,
                                         thickness_m=thick)
    return total


def floor_loss_db(
    n_floors: int | np.ndarray,
    *,
    per_floor_db: float = COST231_FLOOR_LOSS_DB,
    b: float = COST231_FLOOR_B,
) -> np.ndarray:
    """COST 231 multi-wall floor term: ``n^((n+2)/(n+1) - b) * L_f`` (0 for n = 0)."""
    n = np.asarray(n_floors, dtype=np.float64)
    safe = np.maximum(n, 1.0)
    out: np.ndarray = np.where(n > 0, safe ** ((safe + 2.0) / (safe + 1.0) - b) * per_floor_db, 0.0)
    return out


_24GHZ = ("ieee80211b", "ieee80211g", "ieee80211n", "ieee80211bgn", "ble", "bluetooth")
_5GHZ = ("ieee80211a", "ieee80211ac", "ieee80211ax")


def channel_frequency_mhz(standard: str, channel: int) -> float:
    """Centre frequency (MHz) of Wi-Fi ``channel`` in ``standard`` (e.g. 802.11b ch 11: 2462)."""
    std = standard.lower().replace(".", "").replace("-", "").replace("_", "")
    ch = int(channel)
    if std in _24GHZ:
        if ch == 14:
            return 2484.0
        if 1 <= ch <= 13:
            return 2407.0 + 5.0 * ch
        raise ValueError(f"channel == {channel!r}, must be 1..14 for {standard}")
    if std in _5GHZ:
        if 1 <= ch <= 196:
            return 5000.0 + 5.0 * ch
        raise ValueError(f"channel == {channel!r}, must be 1..196 for {standard}")
    raise ValueError(f"standard == {standard!r}, must be one of {', '.join(_24GHZ + _5GHZ)}")
