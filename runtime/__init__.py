"""The phone-side runtime: numpy and the standard library only.

    from deeplocnet.runtime import Classifier, ParticleFilter, RangingModel
    clf = Classifier.load_default()                  # shipped model, LUT form
    pf = ParticleFilter(aps, n_particles=3000, mode="sc", classifier=clf,
                        initial_position=start, seed=0)
    for delta, rssi in stream:                       # metres, dBm (NaN = not heard)
        pf.predict(delta)
        pf.update(rssi)
        mean, cov = pf.estimate()
    pf.reset(initial_position=None)                  # start again (the bridge's reset)

``FastSLAM(prior_aps, ap_std=..., <same arguments>)`` also refines the AP map
(``ap_estimates()``). ``save_floor_map`` / ``load_floor_map``: a ``FloorMap`` in a small
``.npz`` (runtime/floormap_file.py). The real-phone filter's settings: ``runtime/phone.py``.
Shapes: ``aps`` is ``(M, dim)`` with dim 2 or 3; a reading vector is ``(M,)``
in the same order. Units: metres, dBm, MHz. Probabilities are
``[p_LOS, p_NLOS]``.
"""

from deeplocnet.runtime.classifier import Classifier, LUTClassifier, MLPClassifier
from deeplocnet.runtime.fastslam import FastSLAM
from deeplocnet.runtime.floormap import FloorMap
from deeplocnet.runtime.floormap_file import load_floor_map, save_floor_map
from deeplocnet.runtime.particle_filter import ParticleFilter
from deeplocnet.runtime.ranging import RangingModel, free_space_loss_db

__all__ = [
    "Classifier", "FastSLAM", "FloorMap", "LUTClassifier", "MLPClassifier", "ParticleFilter",
    "RangingModel", "free_space_loss_db", "load_floor_map", "save_floor_map",
]
