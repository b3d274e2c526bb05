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


def test_every_cli_command_in_the_readme_is_registered() -> None:
    named = set(re.findall(r"`deeplocnet ([a-z-]+)", README))
    assert named, "README names no deeplocnet commands"
    assert named <= set(COMMANDS), f"README names unknown commands: {named - set(COMMANDS)}"
