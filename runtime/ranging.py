"""RSSI <-> distance, by the log-distance path-loss model (FSPL when n = 2).

    rm = RangingModel(tx_power_dbm=0.0, frequency_mhz=2437.0)
    rm.distance(-60.0)        # metres, about 9.8
    rm.rssi(9.8)              # dBm, about -60

Free-space path loss, with the constant right (NOTES erratum 2; the paper's
printed formula is garbled):

    PL_dB(d) = 20 log10(d_km) + 20 log10(f_MHz) + 32.44

The general form used here is log-distance with exponent ``n`` and the loss
``PL0`` at the reference distance ``d0`` (default: the free-space loss at
1 m, so n = 2 is exactly FSPL):

    RSSI = P_tx - PL0 - 10 n log10(d / d0)
    d    = d0 * 10 ** ((P_tx - PL0 - RSSI) / (10 n))

Every parameter may be a scalar or an array broadcastable against the
readings (one value per AP, say).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

FSPL_CONSTANT_DB = 32.44  # for d in km and f in MHz


def free_space_loss_db(distance_m: ArrayLike, frequency_mhz: ArrayLike) -> NDArray[np.float64]:
    """Free-space path loss in dB at ``distance_m`` metres and ``frequency_mhz``."""
    d_km = np.asarray(distance_m, dtype=np.float64) / 1000.0
    f = np.asarray(frequency_mhz, dtype=np.float64)
    out: NDArray[np.float64] = 20.0 * np.log10(d_km) + 20.0 * np.log10(f) + FSPL_CONSTANT_DB
    return out


class RangingModel:
    """Maps RSSI (dBm) to distance (m) and back.

    Parameters
    ----------
    tx_power_dbm : transmit power (EIRP) in dBm; the paper's simulations use 0.
    path_loss_exponent : ``n``; 2 is free space.
    frequency_mhz : carrier frequency in MHz (2437 = 2.4 GHz channel 6).
    reference_loss_db : loss at ``reference_distance_m``; ``None`` means the
        free-space loss there.
    reference_distance_m : ``d0`` in metres.
    min_distance_m : distances returned are at least this (ranging closer
        than a few centimetres is meaningless and 0 breaks logs downstream).
    """

    def __init__(
        self,
        *,
        tx_power_dbm: ArrayLike = 0.0,
        path_loss_exponent: ArrayLike = 2.0,
        frequency_mhz: ArrayLike = 2437.0,
        reference_loss_db: ArrayLike | None = None,
        reference_distance_m: float = 1.0,
        min_distance_m: float = 0.05,
    ) -> None:
        self.tx_power_dbm = np.asarray(tx_power_dbm, dtype=np.float64)
        self.path_loss_exponent = np.asarray(path_loss_exponent, dtype=np.float64)
        self.frequency_mhz = np.asarray(frequency_mhz, dtype=np.float64)
        if not np.all(np.isfinite(self.tx_power_dbm)):
            raise ValueError(f"tx_power_dbm == {tx_power_dbm!r}, must be finite")
        if not np.all(self.path_loss_exponent > 0):
            raise ValueError(f"path_loss_exponent == {path_loss_exponent!r}, must be > 0")
        if not np.all(self.frequency_mhz > 0):
            raise ValueError(f"frequency_mhz == {frequency_mhz!r}, must be > 0")
        if not reference_distance_m > 0:
            raise ValueError(f"reference_distance_m == {reference_distance_m!r}, must be > 0")
        if not min_distance_m > 0:
            raise ValueError(f"min_distance_m == {min_distance_m!r}, must be > 0")
        self.reference_distance_m = float(reference_distance_m)
        self.min_distance_m = float(min_distance_m)
        if reference_loss_db is None:
            self.reference_loss_db = free_space_loss_db(self.reference_distance_m, self.frequency_mhz)
        else:
            self.reference_loss_db = np.asarray(reference_loss_db, dtype=np.float64)
            if not np.all(np.isfinite(self.reference_loss_db)):
                raise ValueError(f"reference_loss_db == {reference_loss_db!r}, must be finite")

    def distance(self, rssi_dbm: ArrayLike) -> NDArray[np.float64]:
        """Distance in metres implied by ``rssi_dbm`` (vectorised)."""
        rssi = np.asarray(rssi_dbm, dtype=np.float64)
        exponent = (self.tx_power_dbm - self.reference_loss_db - rssi) / (
            10.0 * self.path_loss_exponent
        )
        with np.errstate(over="ignore"):  # absurd readings give inf metres: the honest answer
            d: NDArray[np.float64] = self.reference_distance_m * np.power(10.0, exponent)
        return np.maximum(d, self.min_distance_m)

    def rssi(self, distance_m: ArrayLike) -> NDArray[np.float64]:
        """Mean RSSI in dBm at ``distance_m`` metres (the forward model, no walls)."""
        d = np.maximum(np.asarray(distance_m, dtype=np.float64), self.min_distance_m)
        out: NDArray[np.float64] = (
            self.tx_power_dbm
            - self.reference_loss_db
            - 10.0 * self.path_loss_exponent * np.log10(d / self.reference_distance_m)
        )
        return out

    def __repr__(self) -> str:
        return (
            f"RangingModel(tx_power_dbm={self.tx_power_dbm.tolist()}, "
            f"path_loss_exponent={self.path_loss_exponent.tolist()}, "
            f"frequency_mhz={self.frequency_mhz.tolist()})"
        )
