"""JSON lines in, JSON lines out: the boundary a phone app talks to.

    from deeplocnet.android_stub.bridge import Bridge
    b = Bridge()
    b.handle('{"type":"config","aps":[{"bssid":"aa:bb:cc:dd:ee:01","x":0,"y":0}, ...]}')
    b.handle('{"type":"step","t":1.0,"length":0.7,"heading":0.0}')         # -> None
    b.handle('{"type":"scan","t":2.0,"results":[{"bssid":"aa:bb:cc:dd:ee:01",'
             '"level":-60,"frequency":2412}]}')
    # -> '{"t": 2.0, "x": ..., "y": ..., "z": null, "cov": [[...]], "n_used": 1, ...}'

From Kotlin through Chaquopy: ``bridge.callAttr("handle", line)?.toString()``. From a
shell: ``deeplocnet-bridge < lines.jsonl``. Line types: see :mod:`.protocol`.

Answers: a scan answers its pose (``z`` is null in 2D) with ``cov``, ``n_used`` (readings
the filter used), ``n_unknown`` (BSSIDs not in the config, ignored) and ``n_rejected``
(levels no chip reports, e.g. >= 0 dBm); config and reset answer ``{"ok": ...}``; an imu
line answers ``{"ok": "imu", "steps": [[t, length, heading], ...]}``, the steps it found and
applied (sample clock, metres, map-frame radians), with ``"no_heading": n`` when n steps came
before the session's first rotation sample (their heading is unknown: counted, not applied);
motion and step lines answer nothing. Any bad line answers
``{"error": "...", "line": k}`` and changes nothing; the stream goes on.

Motion is accumulated, not applied line by line: the filter predicts once per scan with the
summed displacement and a noise of ``motion_std * sqrt(path length)`` (plus
``motion_floor_std``). For additive Gaussian noise in the map frame that is the same
distribution as one predict per line with variance proportional to its length, at a cost
per motion line of a few float additions - so 50 Hz motion between throttled scans (Android
9+: 4 scans per 2 minutes in the foreground) costs nothing and does not inflate the noise.
A step line goes to the filter's ``predict_step`` at once, with a noise of
``motion_std * sqrt(length)``: the same distribution as folding it into the scan's predict,
and the runtime sees each step's heading.
An imu line's samples go through the session's streaming :class:`~deeplocnet.runtime.pdr.PDR`
(reset with the filter), in time order across the two streams (rotation samples in chunks of
``ROTATION_CHUNK``, each followed by the accelerometer samples up to its last time, so a step's
heading window is still in the PDR's ring), which gives the steps of an offline run on the same
samples whatever the batch sizes, provided both streams are cut at the same time. Each step is
applied as a step line; its heading is the PDR's plus ``map_x_bearing - pi/2``.
Each reading's ``frequency`` sets that AP's ranging frequency (FSPL depends on it).

**The real-phone filter** (a config with ``"apmap"`` instead of ``"aps"``): the filter the trace
experiments measure on real phones (``runtime/phone.py``, ``experiments/trace_filters.py``):
the AP map's usable APs with the dB likelihood from its fit, the pose states (``"pose"``,
default true), the walls of an optional ``"floor_map"`` file (``runtime/floormap_file.py``;
write one with ``python -m deeplocnet.android_stub.floor_map``). A step line is the filter's
``predict_step`` with its own noise (``motion_std``, here metres per step and axis, default
``phone.MOTION_STD_M``); a scan's readings of the map's BSSIDs (levels no chip reports are
dropped and counted first) go through ``phone.scan_readings`` (one per radio, the strongest
30) into one update; motion lines, if any, are predicted first as above; the pose answered is
``phone.mode_mean`` (``cov`` is the cloud's about its weighted mean). ``initial_position``
starts the cloud there (``initial_std`` default ``phone.START_STD_M``); without it, uniform
over the floor map's free cells, and with a ``"fingerprints"`` file (``deeplocnet calibrate
--fingerprints``; runtime/fingerprints.py) the first scan hearing three of its BSSIDs weighs
that cloud by its nearest fingerprints' density before its update, the next
``FP_SCANS - 1`` such scans after theirs at power ``FP_LATER_POWER``: the unknown start of
``filter_track`` (give it 10x the particles, as evaluate-traces does). The same calls in the
same order as ``filter_track`` with the same seed: the same track, bit for bit
(``tests/test_android_bridge_phone.py``). ``reset`` rebuilds the filter from the files read at
config (not read again).

The config's ``model`` is a file in the bridge's models folder (``Bridge(model_dir=...)``;
default ``$DEEPLOCNET_BRIDGE_MODELS``, else the runtime's shipped ``runtime/models``): a
name there, or a path that resolves inside it. Anything else - missing, outside the
folder (``../``, an absolute path elsewhere, a symlink out), not a regular file - gets
one and the same error, so the answer does not tell whether a file exists elsewhere. The
same holds for ``apmap``, ``floor_map`` and ``fingerprints``.
"""

from __future__ import annotations

import json
import math
import os
import sys
from importlib import resources
from typing import Any

import numpy as np
from numpy.typing import NDArray

from deeplocnet.android_stub.protocol import (
    MAX_APMAP_PAIRS,
    Config,
    Imu,
    Message,
    Motion,
    ProtocolError,
    Reset,
    Scan,
    Step,
    parse_line,
)
from deeplocnet.runtime import Classifier, FastSLAM, FloorMap, ParticleFilter, RangingModel, phone
from deeplocnet.runtime.apmap import APMap
from deeplocnet.runtime.fingerprints import (
    FP_LATER_POWER,
    FP_SCANS,
    Fingerprints,
    StartDensity,
    start_area_m2,
)
from deeplocnet.runtime.floormap_file import load_floor_map
from deeplocnet.runtime.pdr import HEADING_RING, PDR, WEINBERG_K

DEFAULT_FREQUENCY_MHZ = 2437.0  # 2.4 GHz channel 6
DEFAULTS = {
    "motion_std": 0.3,          # m per sqrt(m) travelled
    "motion_floor_std": 0.1,    # m per scan; keeps particle diversity when standing still
    "default_frequency_mhz": DEFAULT_FREQUENCY_MHZ,
    "tx_power_dbm": 0.0,        # the paper's simulations
    "path_loss_exponent": 2.0,  # free space
    "weinberg_k": WEINBERG_K,
    "map_x_bearing": math.pi / 2,  # the map's +x is east (the ILC floor frame)
    # a phone is the device that gets carried off with the app paused: the runtime's kidnap test
    # is on here (off in the runtime, whose paper tables keep their random streams); "false" in a
    # config turns it off. Measured in docs/RESULTS.md "Kidnapped device".
    "kidnap_detection": True,
}
# an apmap config (the real-phone filter, runtime/phone.py) starts from these instead; a
# "motion_std" there is metres per step and axis, as the filter's predict_step reads it
PHONE_DEFAULTS = {
    **DEFAULTS,
    "motion_std": phone.MOTION_STD_M,
    # the measured filter (2.4 m on the ILC traces) runs without the kidnap test; not measured
    # with the dB likelihood on real walks, so not on by default there
    "kidnap_detection": False,
    "pose": True,
}
# a fingerprint file's dense matrix, fingerprints x BSSIDs (8 bytes each): 64 MiB at most
MAX_FINGERPRINT_CELLS = 8 * 2**20
PhoneFiles = tuple[APMap, "FloorMap | None", "NDArray[np.intp]", "Fingerprints | None"]
# rotation samples fed to the PDR before the accelerometer samples up to their time: well under
# its ring, so a step's heading window (1 s, 200 samples at 200 Hz) is never overwritten
ROTATION_CHUNK = HEADING_RING // 8


class Bridge:
    """One localisation session; ``handle(line)`` is the whole API."""

    def __init__(self, model_dir: str | os.PathLike[str] | None = None) -> None:
        self.model_dir = os.path.realpath(os.fspath(model_dir) if model_dir is not None
                                          else default_model_dir())
        self.config: Config | None = None
        self.filter: ParticleFilter | FastSLAM | None = None
        # an apmap config's files, read once (reset rebuilds the filter from them)
        self._phone: PhoneFiles | None = None
        self._fp_left = 0           # an unknown start's fingerprint scans still to weigh
        self._fp_area = 1.0         # m^2 its density's outlier share spreads over
        self.lines = 0
        self.errors = 0
        self.scans = 0
        self._clear_stream()

    # -- the API ------------------------------------------------------------
    def handle(self, line: str) -> str | None:
        """Answer one input line with one output line, or ``None`` (motion, step)."""
        self.lines += 1
        try:
            answer = self.handle_message(parse_line(line))
            # inside the guard: an answer holding inf or NaN (a runtime fault) is an error line
            return None if answer is None else json.dumps(answer, allow_nan=False)
        except ProtocolError as exc:
            error = self._error(str(exc))
        except Exception as exc:  # noqa: BLE001 - the boundary must survive a runtime bug
            error = self._error(f"internal error: {type(exc).__name__}: {exc}")
        return json.dumps(error)

    def handle_message(self, msg: Message) -> dict[str, Any] | None:
        """The same on a parsed message; raises :class:`ProtocolError` on a bad one."""
        if isinstance(msg, Config):
            return self._configure(msg)
        if self.config is None or self.filter is None:
            raise ProtocolError("no config yet: send a config line first")
        if isinstance(msg, Reset):
            self._configure(self.config, self._phone)
            return {"ok": "reset"}
        if isinstance(msg, Imu):
            self._check_sample_order(msg)  # before the line's time: a refused line changes nothing
        self._check_time(msg.t)
        if isinstance(msg, Motion):
            self._move(np.asarray(msg.delta[: self.config.dim]))
            return None
        if isinstance(msg, Step):
            self._step(msg.length, msg.heading)
            return None
        if isinstance(msg, Imu):
            steps, no_heading = self._imu(msg)
            return {"ok": "imu", "steps": steps, **({"no_heading": no_heading} if no_heading else {})}
        return self._scan(msg)

    # -- state --------------------------------------------------------------
    def _clear_stream(self) -> None:
        self.last_t = -math.inf
        dim = self.config.dim if self.config else 3
        self._pending = np.zeros(dim)
        self._path = 0.0
        self.pdr = PDR(k=self._opts["weinberg_k"] if self.config else WEINBERG_K)
        self._t_acc = self._t_rot = -math.inf  # the last imu samples' times

    def _configure(self, cfg: Config, files: PhoneFiles | None = None) -> dict[str, Any]:
        if cfg.apmap is not None:
            return self._configure_phone(cfg, files or self._phone_files(cfg))
        opts = {**DEFAULTS, **dict(cfg.options)}
        classifier = _classifier(cfg, self.model_dir) if cfg.mode != "nc" else None
        aps = np.array([a.position for a in cfg.aps], dtype=np.float64)
        freq = np.full(len(cfg.aps), float(opts["default_frequency_mhz"]))
        kwargs: dict[str, Any] = {
            "n_particles": cfg.n_particles, "mode": cfg.mode, "classifier": classifier,
            "seed": cfg.seed, "motion_std": opts["motion_floor_std"],
        }
        for key in ("sensing_range", "measurement_std", "bounds", "initial_position",
                    "initial_std", "nlos_model", "kidnap_detection", "pose"):
            if key in opts:
                kwargs[key] = np.asarray(opts[key]) if key == "bounds" else opts[key]
        if cfg.algo == "fastslam" and "ap_std" in opts:
            kwargs["ap_std"] = opts["ap_std"]
        try:
            ranging = self._ranging_for(freq, opts)
            flt = (FastSLAM if cfg.algo == "fastslam" else ParticleFilter)(
                aps, ranging=ranging, **kwargs
            )
        except ValueError as exc:
            raise ProtocolError(f"config: {exc}") from None
        # only now, with everything valid, replace the session
        self.config, self.filter, self._opts, self._freq = cfg, flt, opts, freq
        self._phone = None
        self._index = {a.bssid: i for i, a in enumerate(cfg.aps)}
        self._clear_stream()
        return {"ok": "config", "algo": cfg.algo, "mode": cfg.mode, "dim": cfg.dim,
                "n_aps": len(cfg.aps), "n_particles": cfg.n_particles, "nbytes": flt.nbytes}

    def _phone_files(self, cfg: Config) -> PhoneFiles:
        """An apmap config's files from the bridge's folder: the map's usable APs, the floor map,
        the radio groups, the fingerprints."""
        assert cfg.apmap is not None
        path = confined_file(cfg.apmap, self.model_dir, "apmap")
        try:
            full = APMap.load(path)
        except (OSError, ValueError) as exc:
            raise ProtocolError(f"config: apmap {cfg.apmap!r} is not a readable AP map ({exc})") from None
        amap = full.select(full.usable)
        if amap.n_aps == 0:
            raise ProtocolError(f"config: apmap {cfg.apmap!r} has no usable AP (quality 'ok') of its "
                                f"{full.n_aps}")
        # the PF's work arrays hold the readings an update uses (phone.filter_kwargs' max_readings);
        # FastSLAM keeps a map of every AP per particle
        rows = amap.n_aps if cfg.algo == "fastslam" else min(amap.n_aps, phone.MAX_APS_PER_SCAN)
        if cfg.n_particles * rows > MAX_APMAP_PAIRS:
            what = "APs (FastSLAM: a map per particle)" if cfg.algo == "fastslam" else "readings per scan"
            raise ProtocolError(f"config: n_particles == {cfg.n_particles} x {rows} {what} is "
                                f"{cfg.n_particles * rows} particle-AP pairs, at most {MAX_APMAP_PAIRS} "
                                "(memory)")
        fm = None
        if cfg.floor_map is not None:
            fpath = confined_file(cfg.floor_map, self.model_dir, "floor_map")
            try:
                fm = load_floor_map(fpath)
            except (OSError, ValueError) as exc:
                raise ProtocolError(f"config: floor_map {cfg.floor_map!r} is not a readable floor-map "
                                    f"file ({exc})") from None
        fps = None
        if cfg.fingerprints is not None:
            ppath = confined_file(cfg.fingerprints, self.model_dir, "fingerprints")
            try:
                fps = Fingerprints.load(ppath, max_cells=MAX_FINGERPRINT_CELLS)
            except (OSError, ValueError) as exc:
                raise ProtocolError(f"config: fingerprints {cfg.fingerprints!r} is not a usable "
                                    f"fingerprint file ({exc})") from None
        return amap, fm, phone.radio_groups(amap.bssids, amap.freq_mhz), fps

    def _configure_phone(self, cfg: Config, files: PhoneFiles) -> dict[str, Any]:
        """The real-phone filter (runtime/phone.py) over the AP map's usable APs."""
        amap, fm, _, fps = files
        opts = {**PHONE_DEFAULTS, **dict(cfg.options)}
        start = opts.get("initial_position")
        kw = phone.filter_kwargs(amap, floor_map=fm, bounds=opts.get("bounds"),
                                 start_xy=None if start is None else np.asarray(start, dtype=np.float64),
                                 n_particles=cfg.n_particles, seed=cfg.seed)
        kw.update(motion_std=opts["motion_std"], pose=opts["pose"], kidnap_detection=opts["kidnap_detection"])
        for key in ("initial_std", "sensing_range"):
            if key in opts:
                kw[key] = opts[key]
        if kw.get("bounds") is None:
            kw.pop("bounds", None)
        try:
            if cfg.algo == "fastslam":
                flt: ParticleFilter | FastSLAM = FastSLAM(
                    amap.positions, ap_std=opts.get("ap_std", phone.AP_STD_M), **kw)
            else:
                flt = ParticleFilter(amap.positions, **kw)
        except ValueError as exc:
            raise ProtocolError(f"config: {exc}") from None
        self.config, self.filter, self._opts, self._phone = cfg, flt, opts, files
        self._index = {b: i for i, b in enumerate(amap.bssids)}
        self._freq = amap.freq_mhz.copy()
        self._clear_stream()
        # the unknown start's fingerprint scans still to weigh (trace_filters.filter_track's rule)
        self._fp_left = FP_SCANS if start is None and fps is not None else 0
        self._fp_area = start_area_m2(fm, flt.bounds)
        return {"ok": "config", "algo": cfg.algo, "mode": cfg.mode, "dim": 2, "n_aps": amap.n_aps,
                "n_particles": cfg.n_particles, "nbytes": flt.nbytes + (fps.nbytes if fps else 0),
                "apmap": cfg.apmap, "floor_map": cfg.floor_map, "fingerprints": cfg.fingerprints,
                "pose": bool(opts["pose"])}

    @staticmethod
    def _ranging_for(freq: NDArray[np.float64], opts: dict[str, Any]) -> RangingModel:
        return RangingModel(tx_power_dbm=opts["tx_power_dbm"],
                            path_loss_exponent=opts["path_loss_exponent"],
                            frequency_mhz=freq.copy())

    def _check_time(self, t: float) -> None:
        if t < self.last_t:
            raise ProtocolError(
                f"t == {t!r} is before the previous line's t == {self.last_t!r} (out of order)"
            )
        self.last_t = t

    def _move(self, delta: NDArray[np.float64]) -> None:
        self._pending += delta
        self._path += float(np.sqrt(delta @ delta))

    def _step(self, length: float, heading: float) -> None:
        """A step line's move: noise motion_std * sqrt(length), as a motion line of that length."""
        assert self.filter is not None
        if self._phone is not None:   # the phone filter's own step noise, every step (trace_filters)
            self.filter.predict_step(length, heading)
        elif length > 0:
            std = self._opts["motion_std"] * math.sqrt(length)
            self.filter.predict_step(length, heading, motion_std=std)

    def _check_sample_order(self, msg: Imu) -> None:
        for key, rows, last in (("acc", msg.acc, self._t_acc), ("rot", msg.rot, self._t_rot)):
            if rows and rows[0][0] <= last:
                raise ProtocolError(f"{key}[0] t == {rows[0][0]!r} is not after the previous imu "
                                    f"line's last {key} sample, t == {last!r}")

    def _imu(self, msg: Imu) -> tuple[list[list[float]], int]:
        """Feed the samples to the PDR in time order; apply and return the steps found, and the
        number left out for want of a heading (before the first rotation sample: they come first)."""
        before = self.pdr.n_steps_without_heading
        acc = np.array(msg.acc, dtype=np.float64).reshape(-1, 4)
        rot = np.array(msg.rot, dtype=np.float64).reshape(len(msg.rot), len(msg.rot[0]) if msg.rot else 4)
        if len(acc):
            self._t_acc = float(acc[-1, 0])
        if len(rot):
            self._t_rot = float(rot[-1, 0])
        events = []
        ia = 0
        for ir in range(0, len(rot), ROTATION_CHUNK):
            r = rot[ir: ir + ROTATION_CHUNK]
            self.pdr.feed_rotation(*r.T)
            ja = int(np.searchsorted(acc[:, 0], r[-1, 0], side="right"))
            if ja > ia:
                events += self.pdr.feed_accel(*acc[ia:ja].T)
            ia = max(ia, ja)
        if ia < len(acc):
            events += self.pdr.feed_accel(*acc[ia:].T)
        no_heading = self.pdr.n_steps_without_heading - before
        offset = self._opts["map_x_bearing"] - math.pi / 2
        steps = [[ev.t, ev.length, ev.heading + offset] for ev in events[no_heading:]]
        for _, length, heading in steps:
            self._step(length, heading)
        return steps, no_heading

    def _scan(self, msg: Scan) -> dict[str, Any]:
        assert self.filter is not None and self.config is not None
        if self._phone is not None:
            return self._phone_scan(msg)
        flt, opts = self.filter, self._opts
        rssi = np.full(flt.n_aps, np.nan)
        freq = self._freq.copy()
        n_unknown = 0
        for r in msg.results:
            i = self._index.get(r.bssid)
            if i is None:
                n_unknown += 1
            elif not r.level <= rssi[i]:  # first reading, or a stronger duplicate
                rssi[i] = r.level
                freq[i] = r.frequency if r.frequency is not None else opts["default_frequency_mhz"]
        if not np.array_equal(freq, self._freq):
            flt.ranging = self._ranging_for(freq, opts)
            self._freq = freq
        # one predict for all the motion since the last scan (see the module docstring)
        std = math.hypot(opts["motion_floor_std"], opts["motion_std"] * math.sqrt(self._path))
        flt.predict(self._pending, motion_std=std)
        self._pending[:] = 0.0
        self._path = 0.0
        rejected = flt.rejected_readings
        flt.update(rssi)
        self.scans += 1
        mean, cov = flt.estimate()
        return {
            "t": msg.t, "x": float(mean[0]), "y": float(mean[1]),
            "z": float(mean[2]) if self.config.dim == 3 else None,
            "cov": cov.tolist(), "n_used": int(flt.n_used), "n_unknown": n_unknown,
            "n_rejected": int(flt.rejected_readings - rejected),
        }

    def _phone_scan(self, msg: Scan) -> dict[str, Any]:
        """An apmap config's scan: the readings of the map's usable APs (a BSSID heard twice keeps
        its strongest), invalid levels dropped and counted, one per radio, the strongest
        ``phone.MAX_APS_PER_SCAN`` (``phone.scan_readings``), one update; the motion lines since
        the last scan first (none with step lines: they were applied). Pose: ``phone.mode_mean``."""
        assert self.filter is not None and self._phone is not None
        flt, opts = self.filter, self._opts
        rssi = np.full(flt.n_aps, np.nan)
        n_unknown = n_rejected = 0
        for r in msg.results:
            i = self._index.get(r.bssid)
            if i is None:
                n_unknown += 1
            elif not (phone.MIN_VALID_DBM < r.level < 0.0):   # what the runtime skips: no slot among the 30
                n_rejected += 1
            elif not r.level <= rssi[i]:
                rssi[i] = r.level
        if self._path > 0.0:
            std = math.hypot(opts["motion_floor_std"], opts["motion_std"] * math.sqrt(self._path))
            flt.predict(self._pending, motion_std=std)
            self._pending[:] = 0.0
            self._path = 0.0
        density = self._start_density(msg) if self._fp_left > 0 else None
        first = density is not None and self._fp_left == FP_SCANS
        if density is not None and first:   # the cloud over the floor, weighed on the first fix
            flt.weigh(density.log_density(0, flt.particles[:, :2]))
        if np.isfinite(rssi).any():
            flt.update(phone.scan_readings(rssi, self._phone[2]))
        if density is not None:
            if not first:
                flt.weigh(FP_LATER_POWER * density.log_density(0, flt.particles[:, :2]))
            self._fp_left -= 1
        self.scans += 1
        xy = phone.mode_mean(flt.particles[:, :2], flt.w)
        _, cov = flt.estimate()
        return {"t": msg.t, "x": float(xy[0]), "y": float(xy[1]), "z": None, "cov": cov.tolist(),
                "n_used": int(flt.n_used), "n_unknown": n_unknown, "n_rejected": n_rejected}

    def _start_density(self, msg: Scan) -> StartDensity | None:
        """The scan's fingerprint density for an unknown start (None if it hears fewer than three
        of the fingerprints' BSSIDs): its valid levels, the strongest per BSSID."""
        assert self._phone is not None and self._phone[3] is not None
        fps = self._phone[3]
        levels: dict[str, float] = {}
        for r in msg.results:
            if phone.MIN_VALID_DBM < r.level < 0.0 and not r.level <= levels.get(r.bssid, -math.inf):
                levels[r.bssid] = r.level
        density = StartDensity(fps, fps.query(levels), self._fp_area)
        return density if bool(density.placeable[0]) else None

    def _error(self, message: str) -> dict[str, Any]:
        self.errors += 1
        return {"error": message, "line": self.lines}


def default_model_dir() -> str:
    """``$DEEPLOCNET_BRIDGE_MODELS``, else the runtime's shipped models folder."""
    env = os.environ.get("DEEPLOCNET_BRIDGE_MODELS")
    if env:
        return env
    return str(resources.files("deeplocnet.runtime").joinpath("models"))


def confined_file(name: str, folder: str, key: str) -> str:
    """``name`` resolved inside ``folder`` (a real path), or one error for every refusal (the
    config key ``key`` named): missing, outside, the folder itself, not a regular file."""
    path = os.path.realpath(os.path.join(folder, name))
    if os.path.commonpath([path, folder]) != folder or path == folder or not os.path.isfile(path):
        what = "a model file" if key == "model" else "a file"
        raise ProtocolError(f"config: {key} {name!r} is not {what} in the bridge's models "
                            f"folder {folder} (give a file name there)")
    return path


def _classifier(cfg: Config, folder: str) -> Classifier:
    """The model a classified mode needs: ``cfg.model`` (inside ``folder``) or the shipped default."""
    path = confined_file(cfg.model, folder, "model") if cfg.model else None
    try:
        return Classifier.load(path) if path else Classifier.load_default()
    except (OSError, ValueError) as exc:
        source = cfg.model or "the shipped default model"
        raise ProtocolError(
            f"config: mode {cfg.mode!r} needs a LOS/NLOS classifier and {source} is not "
            f"available ({exc}); use mode 'nc' or give \"model\": a path to model.npz or lut.npz"
        ) from None


def main(argv: list[str] | None = None) -> int:
    """``deeplocnet-bridge``: stdin lines -> stdout lines; a summary on stderr; exit 0."""
    args = sys.argv[1:] if argv is None else argv
    if args and args[0] in ("-h", "--help"):
        print("usage: deeplocnet-bridge < in.jsonl > out.jsonl   (protocol: "
              "deeplocnet.android_stub.protocol, android_stub/README.md)")
        return 0
    bridge = Bridge()
    # bytes in, decoded line by line: an invalid UTF-8 byte becomes U+FFFD in that line (an
    # error answer or an unknown BSSID), where a strict text stream would end the session
    stream = getattr(sys.stdin, "buffer", None)
    for raw in stream if stream is not None else sys.stdin:
        line = raw.decode("utf-8", errors="replace") if isinstance(raw, bytes) else raw
        if not line.strip():
            continue
        answer = bridge.handle(line)
        if answer is not None:
            sys.stdout.write(answer + "\n")
            sys.stdout.flush()  # an app or a pipe may be waiting for this very answer
    print(f"deeplocnet-bridge: {bridge.lines} lines, {bridge.scans} scans, "
          f"{bridge.errors} errors", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
