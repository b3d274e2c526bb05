"""The bridge's line protocol: parse and validate one JSON line into a typed message.

    msg = parse_line('{"type":"step","t":12.5,"length":0.7,"heading":1.57}')
    # -> Step(t=12.5, length=0.7, heading=1.57)

A bad line raises :class:`ProtocolError` with a message naming the field and the bad
value; the bridge turns it into ``{"error": ...}`` and carries on. Standard library only,
besides the choice lists it shares with the runtime (``ALGOS``, ``MODES``, ``NLOS_MODELS``,
declared once there), which the phone carries anyway (this runs under Chaquopy).

Line types (units: metres, radians, dBm, MHz, seconds):

- ``config``: ``aps`` (list of ``{"bssid", "x", "y"[, "z"]}``) or ``apmap`` (the real-phone
  filter, below), optional ``algo``
  (``pf``/``fastslam``), ``mode`` (``nc``/``hc``/``sc``/``mix``), ``n_particles``, ``seed``
  and the tuning keys in :data:`CONFIG_NUMBERS` / :data:`CONFIG_VECTORS` /
  :data:`CONFIG_CHOICES` (``nlos_model``: ``fixed``/``learned``, mix's NLOS density) /
  :data:`CONFIG_FLAGS` (``kidnap_detection``: true/false, the runtime's; the bridge's default is true
  with ``aps``, false with ``apmap``; ``pose``: the runtime's pose states, default false with
  ``aps``, true with ``apmap``).
  Unknown keys are refused (a typo in a config should not pass silently). Numbers are held to physical ranges
  (:data:`CONFIG_LIMITS`; coordinates within :data:`MAX_COORD_M` of the origin of a local
  frame; ``n_particles x len(aps)`` at most :data:`MAX_PAIRS`, :data:`MAX_APMAP_PAIRS` with an
  apmap), so a config cannot ask for
  gigabytes or for a pose that overflows.
  ``apmap``: a calibrated AP map file (``deeplocnet calibrate``'s ``apmap.json``) in the
  bridge's files folder: the real-phone filter of ``runtime/phone.py`` (its usable APs, the dB
  likelihood from its fit, ``pose`` true by default), with an optional ``floor_map`` (a
  ``runtime/floormap_file.py`` file, same folder) and ``fingerprints`` (``deeplocnet calibrate
  --fingerprints``' file, same folder: without ``initial_position``, the first scans' nearest
  fingerprints weigh the cloud spread over the floor). The ranging keys of :data:`APMAP_EXCLUDES`
  do not apply there and are refused; ``mode`` must be ``nc``; 2D only.
- ``motion``: ``t``, ``dx``, ``dy``[, ``dz``]: a displacement in the map frame.
- ``step``: ``t``, ``length``, ``heading``: one PDR step, heading in radians counter-clockwise
  from the map's +x axis (the runtime's ``predict_step``); ``heading_rad``, the older name, is
  read too.
- ``imu``: ``t``, ``acc``: ``[[t, ax, ay, az], ...]`` (``TYPE_ACCELEROMETER``, m/s^2 with
  gravity), ``rot``: ``[[t, x, y, z(, w)], ...]`` (``TYPE_ROTATION_VECTOR`` values[0..3]):
  batches of raw samples, sample times in seconds on the sensor clock
  (``SensorEvent.timestamp / 1e9``), strictly increasing per stream; at most
  :data:`MAX_IMU_SAMPLES` per stream and line. The bridge runs them through the runtime's
  streaming PDR (``runtime/pdr.py``) and applies each step it finds as a step line.
- ``scan``: ``t``, ``results``: list of ``{"bssid", "level", "frequency"}`` (Android
  ``ScanResult`` fields; other fields are ignored, ``frequency`` is optional), or an object
  ``{bssid: level}`` (dBm; no frequencies).
- ``reset``: back to the state right after the last config.

Other line types ignore extra keys, so an app may forward richer objects.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from typing import Any

from deeplocnet.runtime._checks import MODES  # the choice lists, declared once in the runtime
from deeplocnet.runtime.algorithms import ALGOS
from deeplocnet.runtime.measurement import NLOS_MODELS

# one motion or step line moves at most this far: more is a unit or frame bug, not walking
MAX_MOVE_M = 1000.0
# AP positions, bounds and initial_position in a local frame: |coordinate| <= 1000 km. The
# runtime mirrors positions in float32 (6 cm resolution at 1e6 m); UTM-sized numbers belong
# in a local frame anyway
MAX_COORD_M = 1e6
# n_particles x n_aps: the filters hold a few (M, N) float32 work arrays, about 22 bytes per
# pair for a PF and 122 for a 3D FastSLAM (plus a LUT's scratch), so 1e6 pairs is some
# 25-150 MB; the paper's 3000 particles x 45 APs are 135,000
MAX_PAIRS = 1_000_000
# the same for an apmap config (2D, the dB likelihood), counted as particles x 30 (the readings an
# update uses: the PF's work arrays hold no more, runtime max_readings) for a PF and particles x
# usable APs for FastSLAM (its maps): FastSLAM's nbytes with pose states and a floor map is 26-34
# bytes a pair (1000-10000 particles x 347-1300 APs, a scratch run), so some 50 MB at the limit; a
# PF of 10000 particles is 10 MB whatever the map (the unknown start's 10x the known start's 1000)
MAX_APMAP_PAIRS = 1_500_000
# optional positive numbers in a config, with their meaning
CONFIG_NUMBERS = {
    "sensing_range": "metres, the paper's R",
    "measurement_std": "metres, ranging noise per AP",
    "motion_std": "metres per sqrt(metre) travelled (random-walk noise of the motion lines)",
    "motion_floor_std": "metres added at every scan, even standing still",
    "initial_std": "metres around initial_position",
    "ap_std": "metres, prior AP position error (fastslam)",
    "path_loss_exponent": "n of the log-distance model (2 = free space)",
    "default_frequency_mhz": "used for readings without a frequency",
    "weinberg_k": "metres per (m/s^2)^(1/4), the imu line's step length constant",
}
CONFIG_SIGNED = {
    "tx_power_dbm": "dBm, AP transmit power (EIRP)",
    "map_x_bearing": "radians clockwise from north: the compass bearing of the map's +x axis "
                     "(imu lines; default pi/2, x east)",
}
# (min, max) of each number above, in its unit; min is exclusive for the positive ones
CONFIG_LIMITS = {
    "sensing_range": (0.0, 1e4),          # WiFi is not heard kilometres away
    "measurement_std": (0.0, 1e4),
    "motion_std": (0.0, 100.0),
    "motion_floor_std": (0.0, 1e3),
    "initial_std": (0.0, MAX_COORD_M),
    "ap_std": (0.0, 1e4),
    "path_loss_exponent": (0.0, 10.0),    # 1.6-6 measured indoors
    "default_frequency_mhz": (0.0, 1e5),  # up to 100 GHz
    "tx_power_dbm": (-100.0, 100.0),
    "weinberg_k": (0.0, 2.0),             # 0.44 fitted on site1/F1 (runtime/pdr.py)
    "map_x_bearing": (-math.tau, math.tau),
}
# an imu line carries at most this many samples per stream: 40 s at SENSOR_DELAY_GAME's
# 50 Hz, 10 s at 200 Hz; a JSON line of some 100 KB
MAX_IMU_SAMPLES = 2000
# |acceleration component| in m/s^2: phones saturate at 8-16 g; milli-g (1000 at rest) is refused
MAX_ACCEL_MS2 = 500.0
# |rotation-vector component|: a unit quaternion's, plus float rounding on the phone
MAX_ROTATION_COMPONENT = 1.001
CONFIG_VECTORS = ("initial_position", "bounds")
# optional string choices in a config: mix's NLOS range density (runtime/measurement.py)
CONFIG_CHOICES = {"nlos_model": NLOS_MODELS}
# optional true/false switches in a config: the runtime's kidnap test (runtime/kidnap.py) and
# its pose states (heading offset, drift, step scale: runtime/pose.py)
CONFIG_FLAGS = ("kidnap_detection", "pose")
# file names in the bridge's files folder (``Bridge(model_dir=...)``): the classifier, the
# calibrated AP map (runtime/apmap.py), the floor-map file (runtime/floormap_file.py) and the
# survey's fingerprints (runtime/fingerprints.py)
CONFIG_FILES = ("model", "apmap", "floor_map", "fingerprints")
# keys an apmap config refuses: the map's fit gives each AP's level, exponent and dB std, and
# the dB likelihood reads no ranging, no classifier and no frequency
APMAP_EXCLUDES = ("tx_power_dbm", "path_loss_exponent", "measurement_std", "default_frequency_mhz",
                  "nlos_model", "model")
CONFIG_KEYS = {"type", "aps", "algo", "mode", "n_particles", "seed", "dim", *CONFIG_FILES,
               *CONFIG_NUMBERS, *CONFIG_SIGNED, *CONFIG_VECTORS, *CONFIG_CHOICES, *CONFIG_FLAGS}


class ProtocolError(ValueError):
    """A line that cannot be accepted; the message is what the error line says."""


@dataclass(frozen=True)
class Ap:
    bssid: str
    position: tuple[float, ...]


@dataclass(frozen=True)
class Config:
    aps: tuple[Ap, ...]
    dim: int
    algo: str = "pf"
    mode: str = "nc"
    n_particles: int = 1000
    seed: int | None = None
    model: str | None = None
    options: tuple[tuple[str, Any], ...] = ()
    apmap: str | None = None       # the real-phone filter's AP map (then ``aps`` is empty)
    floor_map: str | None = None   # its floor-map file (with ``apmap`` only)
    fingerprints: str | None = None  # its fingerprint file: an unknown start's first scans

    def option(self, key: str, default: Any = None) -> Any:
        return dict(self.options).get(key, default)


@dataclass(frozen=True)
class Motion:
    t: float
    delta: tuple[float, float, float]


@dataclass(frozen=True)
class Step:
    t: float
    length: float
    heading: float


@dataclass(frozen=True)
class Imu:
    """Raw samples: rows ``(t, ax, ay, az)`` and ``(t, x, y, z[, w])``, times strictly increasing."""

    t: float
    acc: tuple[tuple[float, ...], ...]
    rot: tuple[tuple[float, ...], ...]


@dataclass(frozen=True)
class Reading:
    bssid: str
    level: float
    frequency: float | None


@dataclass(frozen=True)
class Scan:
    t: float
    results: tuple[Reading, ...]


@dataclass(frozen=True)
class Reset:
    pass


Message = Config | Motion | Step | Imu | Scan | Reset


def normalise_bssid(value: Any, where: str) -> str:
    """Lower-case ``aa:bb:cc:dd:ee:ff``; Android reports lower case, tables often upper."""
    if not isinstance(value, str) or not value.strip():
        raise ProtocolError(f"{where}bssid == {value!r}, must be a non-empty string")
    return value.strip().lower()


def number(obj: dict[str, Any], key: str, where: str = "", *, required: bool = True,
           positive: bool = False, default: float | None = None) -> float | None:
    """``obj[key]`` as a finite float (bool and strings refused)."""
    if key not in obj or obj[key] is None:
        if required:
            raise ProtocolError(f"{where}{key} is missing")
        return default
    v = obj[key]
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise ProtocolError(f"{where}{key} == {v!r}, must be a number")
    f = _finite(v)
    if f is None:
        raise ProtocolError(f"{where}{key} == {_short(v)}, must be finite")
    if positive and f <= 0:
        raise ProtocolError(f"{where}{key} == {v!r}, must be > 0")
    return f


def _finite(v: int | float) -> float | None:
    """``v`` as a finite float, or None (an int beyond 1e308 overflows float())."""
    try:
        f = float(v)
    except OverflowError:
        return None
    return f if math.isfinite(f) else None


def _short(v: Any) -> str:
    """``repr(v)``, cut to 40 characters (a 400-digit integer need not be echoed)."""
    text = repr(v)
    return text if len(text) <= 40 else f"{text[:20]}...({len(text)} characters)"


def _limited(obj: dict[str, Any], key: str, where: str = "") -> float:
    """A config number inside its :data:`CONFIG_LIMITS` range."""
    lo, hi = CONFIG_LIMITS[key]
    v = _req(obj, key, where)
    positive = key in CONFIG_NUMBERS
    if not (lo < v <= hi if positive else lo <= v <= hi):
        raise ProtocolError(f"{where}{key} == {v!r}, must be in {'(' if positive else '['}{lo:g}, {hi:g}]")
    return v


def _req(obj: dict[str, Any], key: str, where: str = "", **kw: Any) -> float:
    v = number(obj, key, where, **kw)
    assert v is not None
    return v


def parse_line(line: str) -> Message:
    """One protocol line -> a message; raises :class:`ProtocolError` when it is bad."""
    try:
        obj = json.loads(line)
    except (ValueError, RecursionError) as exc:  # ValueError: also ints of more than 4300 digits
        raise ProtocolError(f"not JSON: {exc}") from None
    if not isinstance(obj, dict):
        raise ProtocolError(f"a line must be a JSON object, got {type(obj).__name__}")
    kind = obj.get("type")
    if kind == "config":
        return _config(obj)
    if kind == "motion":
        t = _req(obj, "t")
        delta = (_req(obj, "dx"), _req(obj, "dy"), _req(obj, "dz", required=False, default=0.0))
        if max(abs(d) for d in delta) > MAX_MOVE_M:
            raise ProtocolError(f"motion ({delta}) moves more than {MAX_MOVE_M:g} m in one line")
        return Motion(t, delta)
    if kind == "step":
        t = _req(obj, "t")
        length = _req(obj, "length")
        if not 0 <= length <= MAX_MOVE_M:
            raise ProtocolError(f"length == {obj['length']!r}, must be in 0..{MAX_MOVE_M:g} m")
        return Step(t, length, _heading(obj))
    if kind == "imu":
        return _imu(obj)
    if kind == "scan":
        return _scan(obj)
    if kind == "reset":
        return Reset()
    raise ProtocolError(f"type == {kind!r}, must be one of config, motion, step, imu, scan, reset")


def _heading(obj: dict[str, Any]) -> float:
    """A step's ``heading`` in radians (``heading_rad``, the older name, is read too)."""
    given = [k for k in ("heading", "heading_rad") if obj.get(k) is not None]
    if not given:
        raise ProtocolError("heading is missing (radians, counter-clockwise from the map's +x axis)")
    values = [_req(obj, k) for k in given]
    if len(values) == 2 and values[0] != values[1]:
        raise ProtocolError(f"heading == {values[0]!r} and heading_rad == {values[1]!r}: give one")
    return values[0]


def _imu(obj: dict[str, Any]) -> Imu:
    t = _req(obj, "t")
    if obj.get("acc") is None and obj.get("rot") is None:
        raise ProtocolError("imu: acc and/or rot is missing (rows [t, ax, ay, az] / [t, x, y, z(, w)])")
    acc = _samples(obj.get("acc"), "acc", (4,), MAX_ACCEL_MS2)
    rot = _samples(obj.get("rot"), "rot", (4, 5), MAX_ROTATION_COMPONENT)
    return Imu(t, acc, rot)


def _samples(rows: Any, key: str, widths: tuple[int, ...], max_abs: float) -> tuple[tuple[float, ...], ...]:
    """One imu stream: rows ``[t, values...]`` of one width in ``widths``, finite, the values
    within ``+-max_abs``, the times strictly increasing."""
    if rows is None:
        return ()
    if not isinstance(rows, list):
        raise ProtocolError(f"{key} == {_short(rows)}, must be a list of rows [t, ...]")
    if len(rows) > MAX_IMU_SAMPLES:
        raise ProtocolError(f"{key}: {len(rows)} samples in one line, at most {MAX_IMU_SAMPLES}")
    width = len(rows[0]) if rows and isinstance(rows[0], list) else widths[0]
    out: list[tuple[float, ...]] = []
    for i, row in enumerate(rows):
        if not isinstance(row, list) or len(row) != width or width not in widths:
            want = " or ".join(map(str, widths))
            raise ProtocolError(f"{key}[{i}] == {_short(row)}, must be a list of {want} numbers "
                                f"(the same for every row)")
        values = []
        for j, v in enumerate(row):
            f = None if isinstance(v, bool) or not isinstance(v, (int, float)) else _finite(v)
            if f is None:
                raise ProtocolError(f"{key}[{i}][{j}] == {_short(v)}, must be a finite number")
            if j > 0 and abs(f) > max_abs:
                raise ProtocolError(f"{key}[{i}][{j}] == {f!r}, must be within +-{max_abs:g}")
            values.append(f)
        if out and values[0] <= out[-1][0]:
            raise ProtocolError(f"{key}[{i}] t == {values[0]!r} is not after {key}[{i - 1}] "
                                f"t == {out[-1][0]!r} (sample times must increase)")
        out.append(tuple(values))
    return tuple(out)


def _scan(obj: dict[str, Any]) -> Scan:
    t = _req(obj, "t")
    results = obj.get("results")
    if isinstance(results, dict):   # {bssid: dBm}
        return Scan(t, tuple(Reading(normalise_bssid(b, "results."), _req(results, b, "results."), None)
                             for b in results))
    if not isinstance(results, list):
        raise ProtocolError(f"results == {results!r:.60}, must be a list or a {{bssid: dBm}} object")
    out = []
    for i, r in enumerate(results):
        where = f"results[{i}]."
        if not isinstance(r, dict):
            raise ProtocolError(f"results[{i}] must be an object")
        freq = number(r, "frequency", where, required=False)
        if freq is not None and freq <= 0:
            freq = None  # some chipsets report 0: treat as unknown
        out.append(Reading(normalise_bssid(r.get("bssid"), where), _req(r, "level", where), freq))
    return Scan(t, tuple(out))


def _config(obj: dict[str, Any]) -> Config:
    unknown = sorted(set(obj) - CONFIG_KEYS)
    if unknown:
        raise ProtocolError(f"config: unknown key(s) {', '.join(unknown)}")
    files = {}
    for key in CONFIG_FILES:
        v = obj.get(key)
        if v is not None and (not isinstance(v, str) or not v):
            raise ProtocolError(f"config: {key} == {_short(v)}, must be a file name (a non-empty string)")
        files[key] = v
    if files["apmap"] is not None:
        return _apmap_config(obj, files)
    for key in ("floor_map", "fingerprints"):
        if files[key] is not None:
            raise ProtocolError(f"config: {key} needs apmap (the real-phone filter); with aps there is none")
    aps = obj.get("aps")
    if not isinstance(aps, list) or not aps:
        raise ProtocolError("config: aps must be a non-empty list of {bssid, x, y[, z]} "
                            "(or give apmap: a calibrated AP map file)")
    if not all(isinstance(a, dict) for a in aps):
        raise ProtocolError("config: every entry of aps must be an object")
    has_z = [a.get("z") is not None for a in aps]
    dim = obj.get("dim", 3 if all(has_z) else 2)
    if type(dim) is not int or dim not in (2, 3):  # not 2.0, not True
        raise ProtocolError(f"config: dim == {dim!r}, must be 2 or 3")
    if dim == 3 and not all(has_z):
        raise ProtocolError(f"config: dim 3 needs z for every AP (missing at aps[{has_z.index(False)}])")
    seen: set[str] = set()
    parsed = []
    for i, a in enumerate(aps):
        where = f"aps[{i}]."
        bssid = normalise_bssid(a.get("bssid"), where)
        if bssid in seen:
            raise ProtocolError(f"config: {where}bssid {bssid} is listed twice")
        seen.add(bssid)
        pos = tuple(_req(a, k, where) for k in ("x", "y", "z")[:dim])
        for k, c in zip("xyz", pos, strict=False):
            if abs(c) > MAX_COORD_M:
                raise ProtocolError(f"config: {where}{k} == {c!r}, must be within +-{MAX_COORD_M:g} m")
        parsed.append(Ap(bssid, pos))
    algo, mode, n, seed = _common(obj)
    check_pairs(n, len(parsed))
    return Config(tuple(parsed), dim, algo, mode, n, seed, files["model"], _options(obj, dim))


def _apmap_config(obj: dict[str, Any], files: dict[str, str | None]) -> Config:
    """A config with ``apmap``: the AP map (and floor map) are read by the bridge; 2D, mode nc."""
    if obj.get("aps") is not None:
        raise ProtocolError("config: give aps or apmap, not both")
    refused = [k for k in APMAP_EXCLUDES if obj.get(k) is not None]
    if refused:
        raise ProtocolError(f"config: {', '.join(refused)} does not apply with apmap (the map's fit "
                            "gives each AP's level, exponent and dB std: the dB likelihood ranges nothing)")
    if obj.get("dim", 2) != 2 or isinstance(obj.get("dim"), bool):
        raise ProtocolError(f"config: dim == {obj.get('dim')!r}, an apmap config is 2D (an AP map is planar)")
    algo, mode, n, seed = _common(obj)
    if mode != "nc":
        raise ProtocolError(f"config: mode == {mode!r}, an apmap config takes mode 'nc' (the dB "
                            "likelihood uses no LOS/NLOS classifier)")
    if files["floor_map"] is not None and obj.get("bounds") is not None:
        raise ProtocolError("config: bounds does not apply with floor_map (its free cells bound the cloud)")
    return Config((), 2, algo, mode, n, seed, None, _options(obj, 2), files["apmap"], files["floor_map"],
                  files["fingerprints"])


def check_pairs(n: int, n_aps: int, limit: int = MAX_PAIRS) -> None:
    """``n_particles x n_aps`` at most ``limit`` (:data:`MAX_PAIRS`; an apmap config:
    :data:`MAX_APMAP_PAIRS` is checked by the bridge once the map is read)."""
    if n * n_aps > limit:
        raise ProtocolError(f"config: n_particles == {n} x {n_aps} APs is {n * n_aps} "
                            f"particle-AP pairs, at most {limit} (memory)")


def _common(obj: dict[str, Any]) -> tuple[str, str, int, int | None]:
    """``algo``, ``mode``, ``n_particles`` and ``seed`` of a config, checked."""
    algo = obj.get("algo", "pf")
    if algo not in ALGOS:
        raise ProtocolError(f"config: algo == {algo!r}, must be one of {', '.join(ALGOS)}")
    mode = obj.get("mode", "nc")
    if mode not in MODES:
        raise ProtocolError(f"config: mode == {mode!r}, must be one of {', '.join(MODES)}")
    n = obj.get("n_particles", 1000)
    if isinstance(n, bool) or not isinstance(n, int) or not 0 < n <= 1_000_000:
        raise ProtocolError(f"config: n_particles == {_short(n)}, must be an integer in 1..1000000")
    seed = obj.get("seed")
    if seed is not None and (isinstance(seed, bool) or not isinstance(seed, int) or seed < 0):
        raise ProtocolError(f"config: seed == {seed!r}, must be a non-negative integer or null")
    return algo, mode, n, seed


def _options(obj: dict[str, Any], dim: int) -> tuple[tuple[str, Any], ...]:
    """The optional tuning keys of a config, checked, sorted by name."""
    options: dict[str, Any] = {}
    for key in (*CONFIG_NUMBERS, *CONFIG_SIGNED):
        if obj.get(key) is not None:
            options[key] = _limited(obj, key, "config: ")
    for key in CONFIG_VECTORS:
        if obj.get(key) is not None:
            options[key] = _vector(obj[key], key, dim)
    for key, allowed in CONFIG_CHOICES.items():
        if obj.get(key) is not None:
            if obj[key] not in allowed:
                raise ProtocolError(f"config: {key} == {obj[key]!r}, must be one of {', '.join(allowed)}")
            options[key] = obj[key]
    for key in CONFIG_FLAGS:
        if obj.get(key) is not None:
            if not isinstance(obj[key], bool):
                raise ProtocolError(f"config: {key} == {_short(obj[key])}, must be true or false")
            options[key] = obj[key]
    return tuple(sorted(options.items()))


def _vector(value: Any, key: str, dim: int) -> tuple[Any, ...]:
    """``initial_position`` is ``[x, y(, z)]``; ``bounds`` is ``[[min...], [max...]]``."""
    def row(v: Any) -> tuple[float, ...]:
        ok = isinstance(v, list) and len(v) == dim and all(
            isinstance(c, (int, float)) and not isinstance(c, bool) and _finite(c) is not None for c in v
        )
        if not ok:
            raise ProtocolError(f"config: {key} == {_short(value)}, needs {dim} finite numbers per row")
        out = tuple(float(c) for c in v)
        if max(abs(c) for c in out) > MAX_COORD_M:
            raise ProtocolError(f"config: {key} == {_short(value)}, must be within +-{MAX_COORD_M:g} m")
        return out
    if key == "initial_position":
        return row(value)
    if not isinstance(value, list) or len(value) != 2:
        raise ProtocolError(f"config: bounds == {value!r}, must be [[min...], [max...]]")
    return (row(value[0]), row(value[1]))
