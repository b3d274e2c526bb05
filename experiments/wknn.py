"""WKNN fingerprinting: the baseline an AP-map filter has to beat.

    fp = WKNN.from_traces(survey_traces, k=5, missing_dbm=-100.0)
    xy = fp.locate(trace.wifi.matrix(fp.vocab))     # (S, 2), NaN rows for scans hearing nothing known

Fingerprints are the survey's scans (fresh readings only, the reader's
``matrix(vocab, fresh_only=True)``) at the phone's position at scan time
(waypoints interpolated in time; scans outside the waypoints' span dropped).
A query is compared with every fingerprint by the Euclidean distance in dBm
over the survey's whole BSSID vocabulary, a BSSID not heard counting as
``missing_dbm`` on either side; the ``k`` nearest are averaged with weights
``1 / (distance + eps)`` (inverse distance in signal space). The arithmetic and the file
format are the runtime's (runtime/fingerprints.py); this adds the survey reader.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from deeplocnet.runtime.fingerprints import EPS_DB, Fingerprints
from deeplocnet.sites.apmap_calibration import survey_fingerprints

__all__ = ["EPS_DB", "WKNN"]


class WKNN(Fingerprints):
    """:class:`deeplocnet.runtime.fingerprints.Fingerprints` built from survey traces."""

    @classmethod
    def from_traces(cls, traces: Sequence[Any], *, k: int = 5, missing_dbm: float = -100.0) -> WKNN:
        """Fingerprints from survey traces (``sites.apmap_calibration.survey_fingerprints``)."""
        out = survey_fingerprints(traces, k=k, missing_dbm=missing_dbm, cls=cls)
        assert isinstance(out, WKNN)
        return out
