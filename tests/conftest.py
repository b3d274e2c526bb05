"""Shared fixtures: where ../shared is, real robot trial 1, and a seeded generator."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[1]
SHARED = Path(os.environ.get("DEEPLOCNET_SHARED", REPO.parent / "shared"))


@pytest.fixture(scope="session")
def shared_data() -> Path:
    """``../shared/data`` beside the repo (override with DEEPLOCNET_SHARED)."""
    path = SHARED / "data"
    if not path.is_dir():
        pytest.skip(f"shared data not found at {path}")
    return path


@pytest.fixture(scope="session")
def trial1(shared_data: Path) -> Any:
    """The NAME building's real robot trial 1 (sites.robot_trial.Trial), ground truth included."""
    from deeplocnet.sites.robot_trial import load_trial

    d = shared_data / "name-building"
    return load_trial(d / "aps.csv", d / "trial1" / "wifi.csv", d / "trial1" / "odom.csv",
                      d / "trial1" / "ground_truth.csv")


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(12345)
