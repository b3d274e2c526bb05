"""The README's API example runs as printed, and its commands exist."""

from __future__ import annotations

import re

import numpy as np
import pytest
from conftest import REPO

from deeplocnet.cli import COMMANDS

README = (REPO / "README.md").read_text()


def test_api_example_runs_and_localises(capsys: pytest.CaptureFixture[str]) -> None:
    block = re.search(r"```python\n(.*?)```", README, re.S)
    assert block is not None, "README has no python example"
    namespace: dict[str, object] = {}
    exec(compile(block.group(1), "README.md", "exec"), namespace)
    mean = np.asarray(namespace["mean"])
    assert mean.shape == (2,) and np.all(np.isfinite(mean))
    # one step of about (1, 0.5) from (2, 2): the estimate stays near (3, 2.5)
    assert np.linalg.norm(mean - np.array([3.0, 2.5])) < 2.0
    assert capsys.readouterr().out.strip()
    # and the scan, not the motion alone, shaped it (issue 18: a broken measurement model passed):
    # three APs were used and reweighted the cloud (ESS 462 of 3000 measured, seed 0), and a
    # first AP read 11 dB stronger (about 1 m instead of 3.9 m away) pulls the estimate towards
    # that AP (|mean| 3.919 -> 3.900 m measured; the cloud is only 0.3 m wide, so little)
    pf = namespace["pf"]
    assert pf.n_used == 3 and pf.ess < 0.95 * pf.n_particles  # type: ignore[attr-defined]
    scan = "[-52.0, -71.0, -64.0, np.nan]"
    assert scan in block.group(1), "the README's scan changed: update this test"
    closer: dict[str, object] = {}
    exec(compile(block.group(1).replace(scan, "[-41.0, -71.0, -64.0, np.nan]"), "README.md", "exec"),
         closer)
    capsys.readouterr()
    pulled = np.asarray(closer["mean"])
    assert np.linalg.norm(pulled) < np.linalg.norm(mean) - 0.01


def test_every_cli_command_in_the_readme_is_registered() -> None:
    named = set(re.findall(r"`deeplocnet ([a-z-]+)", README))
    assert named, "README names no deeplocnet commands"
    assert named <= set(COMMANDS), f"README names unknown commands: {named - set(COMMANDS)}"
