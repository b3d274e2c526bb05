"""FilterState: the attributes FilterBase's pieces (runtime/_base.py and its mixins) share.

Annotations only, for the type checker: the constructor (_base.py) sets every one; the
methods one piece calls in another are declared under ``TYPE_CHECKING`` (no runtime stubs).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

if TYPE_CHECKING:
    from deeplocnet.runtime import kidnap, wallcount
    from deeplocnet.runtime.classifier import Classifier
    from deeplocnet.runtime.db_likelihood import DbModel
    from deeplocnet.runtime.floormap import FloorMap
    from deeplocnet.runtime.measurement import MeasurementConfig
    from deeplocnet.runtime.pose import PoseState
    from deeplocnet.runtime.ranging import RangingModel
    from deeplocnet.runtime.weights import ResampleWorkspace

F32 = np.float32


class FilterState:
    """What every piece of a filter may read and write (set in ``FilterBase.__init__``)."""

    # the constructor's checked settings
    aps: NDArray[np.float64]
    n_aps: int
    dim: int
    n_particles: int
    mode: str
    classifier: Classifier | None
    nlos_model: str
    sensing_range: float
    ranging: RangingModel
    measurement_std: NDArray[np.float64]
    motion_std: NDArray[np.float64]
    resample_threshold: float
    recovery_fraction: float
    initial_std: float
    rng: np.random.Generator
    floor_map: FloorMap | None
    wall_penalty: float
    likelihood: str
    db: DbModel | None
    walls_explain_nlos: bool
    hc_nlos: str
    _hc_branch: bool
    max_readings: int | None
    pose: bool
    initial_heading: float
    _temper_auto: bool
    temper_scans: int
    temper_ess: float
    unheard_penalty: float
    heard_penalty: float
    unheard_margin_m: float
    kidnap_detection: bool
    kidnap_threshold: float
    kidnap_fraction: float
    bounds: NDArray[np.float64]
    measurement: MeasurementConfig
    _var32: NDArray[np.float32]
    # state
    _pos: NDArray[np.float64]
    _pos_next: NDArray[np.float64]
    _pos32: NDArray[np.float32]
    logw: NDArray[np.float64]
    w: NDArray[np.float64]
    _ancestry: NDArray[np.intp]
    _anc_next: NDArray[np.intp]
    _pose: PoseState | None
    _wall_loss: wallcount.WallLoss | None
    _kidnap: kidnap.KidnapState | None
    heading_reference: float
    temper_beta: float
    _temper_left: int
    log_evidence: float
    # work buffers
    _noise: NDArray[np.float64]
    _ll: NDArray[np.float64]
    _ll32: NDArray[np.float32]
    _pair: list[NDArray[np.float32]]
    _resample_ws: ResampleWorkspace
    _idx: NDArray[np.intp]
    _blocked: NDArray[np.bool_]
    _nwork: NDArray[np.float32]
    # counters
    rejected_readings: int
    n_used: int
    ess: float
    n_resamples: int
    n_recoveries: int
    n_kidnaps: int

    if TYPE_CHECKING:   # defined in one piece, called from another
        def _uniform(self, out: NDArray[np.float64]) -> None: ...
        def _clip(self) -> None: ...
        def _sync32(self) -> None: ...
        def _renormalise(self) -> None: ...
        def _settle(self, resample: bool = False) -> None: ...
        def _weigh(self, ll: NDArray[np.float64]) -> None: ...
        def _resample(self) -> None: ...
        def _temper(self) -> None: ...
        def _temper_start(self) -> int: ...
        def _recover(self) -> None: ...
        def _misfit(self, idx: NDArray[np.intp], r: NDArray[np.float64],
                    dr: NDArray[np.float64] | None) -> float: ...
        def _kidnap_found(self, misfit: float) -> bool: ...
        def _kidnapped(self) -> None: ...
