"""The executor seam: the same results on local processes and on Ray, failures named by task.

The Ray checks share one local Ray (2 CPUs, a small object store, no
dashboard) started once for the module and shut down after it; they skip
when Ray (the ``distributed`` extra) is not installed.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from deeplocnet.cli import main
from deeplocnet.executor import RAY_MISSING, Executor, TaskFailed, ray_init_kwargs, run_tasks
from deeplocnet.sim.dataset import load_pairs

REPO = Path(__file__).resolve().parents[1]
OFFICE = [str(REPO / "sim" / "layouts" / "TA-Office.lay"), str(REPO / "sim" / "layouts" / "TA-Office.ini")]
EXECUTORS = [Executor("local", 1), Executor("local", 2), Executor("ray", 2)]


@pytest.fixture(scope="module")
def ray_cluster() -> Iterator[str]:
    """The address of a local Ray, for commands run in another process (``--ray-address``)."""
    ray = pytest.importorskip("ray")
    ray.init(**{**ray_init_kwargs(Executor("ray", 2)), "object_store_memory": 100 * 1024**2,
                "log_to_driver": False})
    # this module's helpers travel by value: the workers cannot import tests/
    ray.cloudpickle.register_pickle_by_value(sys.modules[__name__])
    yield str(ray.get_runtime_context().gcs_address)
    ray.shutdown()


def _needs(executor: Executor, request: pytest.FixtureRequest) -> None:
    if executor.kind == "ray":
        request.getfixturevalue("ray_cluster")


def _fails_once(marker: str) -> str:
    """Raises the first time it sees ``marker`` (a file path), returns it the next."""
    if not os.path.exists(marker):
        open(marker, "w").close()
        raise RuntimeError("first try")
    return marker


@pytest.mark.parametrize("executor", EXECUTORS, ids=lambda e: f"{e.kind}{e.jobs}")
def test_results_in_task_order_a_flaky_task_retried_a_failing_one_named(
    executor: Executor, tmp_path: Path, request: pytest.FixtureRequest
) -> None:
    _needs(executor, request)
    assert run_tasks(math.sqrt, [16.0, 1.0, 9.0, 4.0], executor, progress=False) == [4.0, 1.0, 3.0, 2.0]
    markers = [str(tmp_path / f"m{i}") for i in range(3)]
    assert run_tasks(_fails_once, markers, executor, progress=False) == markers
    with pytest.raises(TaskFailed, match=r"^task bad one failed twice: ValueError: math domain error$") as e:
        run_tasks(math.sqrt, [4.0, -1.0, 9.0], executor, ids=["fine", "bad one", "also fine"], progress=False)
    assert e.value.task_id == "bad one"


def _dies(x: int) -> int:
    if x == 1:
        os._exit(3)     # the worker process dies: the pool is broken, nothing to retry on
    return x


def test_a_dead_worker_is_reported_as_such_not_as_a_task_that_failed_twice() -> None:
    with pytest.raises(TaskFailed, match=r"^task 1 lost its worker pool .*BrokenProcessPool"):
        run_tasks(_dies, [0, 1, 2], Executor(jobs=2), progress=False)


def _product_digest(seed: int) -> str:
    """A 500 x 500 product: OpenBLAS sums it differently on 1 and 2 threads (the last bits)."""
    r = np.random.default_rng(seed)
    return hashlib.sha1((r.standard_normal((500, 500)) @ r.standard_normal((500, 500))).tobytes()).hexdigest()


@pytest.mark.parametrize("executor", EXECUTORS[1:], ids=lambda e: f"{e.kind}{e.jobs}")
def test_workers_sum_as_this_process_does(executor: Executor, request: pytest.FixtureRequest) -> None:
    _needs(executor, request)
    here = [_product_digest(s) for s in range(3)]
    assert run_tasks(_product_digest, [0, 1, 2], executor, progress=False) == here


def _json(capsys: pytest.CaptureFixture[str]) -> dict[str, Any]:
    out: dict[str, Any] = json.loads(capsys.readouterr().out)
    return out


def test_localize_trials_are_the_same_on_ray(ray_cluster: str, capsys: pytest.CaptureFixture[str]) -> None:
    args = ["localize", "--layout", OFFICE[0], "--ini", OFFICE[1], "--trials", "8", "--particles", "200",
            "--model", "ratio-rule", "--seed", "3", "--json"]
    assert main(args) == 0
    local = _json(capsys)
    assert main([*args, "--executor", "ray", "--jobs", "2"]) == 0
    on_ray = _json(capsys)
    assert len(local["rmse_m"]["per_trial"]) == 8
    assert on_ray == local      # every per-trial RMSE, mean, CRLB and the config


def _without_timings(obj: Any) -> Any:
    if isinstance(obj, dict):
        return {k: _without_timings(v) for k, v in obj.items() if "seconds" not in k}
    if isinstance(obj, list):
        return [_without_timings(v) for v in obj]
    return obj


def test_crossval_folds_are_the_same_on_ray(ray_cluster: str, tmp_path: Path,
                                            capsys: pytest.CaptureFixture[str]) -> None:
    """In this process on one job, and as ``python -m`` on the cluster (its task functions then
    live in ``__main__``, which Ray pickles by value: the case that once lost the fold inputs)."""
    pytest.importorskip("torch")
    from deeplocnet.sim.dataset import save_pairs
    from deeplocnet.train.crossval import main as cv_main
    from deeplocnet.train.synthetic import separable_pairs

    data = tmp_path / "d.npz"
    save_pairs(data, separable_pairs(n=1600, seed=9, n_layouts=2))
    args = ["--data", str(data), "--arch", "tiny", "--folds", "2", "--epochs", "2", "--batch-size", "128",
            "--quiet", "--json"]
    assert cv_main(args) == 0
    local = _without_timings(_json(capsys))
    run = subprocess.run([sys.executable, "-m", "deeplocnet.train.crossval", *args, "--executor", "ray",
                          "--ray-address", ray_cluster, "--save-dir", str(tmp_path / "ckpt")],
                         capture_output=True, text=True, timeout=120)
    assert run.returncode == 0, run.stderr
    assert len(local["folds"]) == 2
    assert _without_timings(json.loads(run.stdout)) == local
    assert sorted(os.listdir(tmp_path / "ckpt")) == ["tiny_fold0.pt", "tiny_fold1.pt"]  # by the driver


def test_simulate_layouts_arrays_are_the_same_on_ray(ray_cluster: str, shared_data: Path,
                                                     tmp_path: Path) -> None:
    src = tmp_path / "two"
    src.mkdir()
    for name in ("defstr", "homeK_vf"):
        for ext in (".lay", ".ini"):
            (src / f"{name}{ext}").symlink_to(shared_data / "layouts" / f"{name}{ext}")
    args = ["simulate", "--layouts", str(src), "--samples", "40001", "--seed", "5", "--agreement-pairs", "0",
            "--quiet"]
    assert main([*args, "--out", str(tmp_path / "local.npz"), "--jobs", "2"]) == 0
    assert main([*args, "--out", str(tmp_path / "ray.npz"), "--executor", "ray"]) == 0
    a, b = load_pairs(tmp_path / "local.npz"), load_pairs(tmp_path / "ray.npz")
    assert sorted(set(a.layout.tolist())) == ["defstr", "homeK_vf"] and len(a) == 40001
    for field in ("rx", "ap", "ap_index", "de", "dr", "rssi_dbm", "los", "layout"):
        np.testing.assert_array_equal(getattr(a, field), getattr(b, field), err_msg=field)


def test_a_failing_task_fails_the_run_in_one_line_and_writes_nothing(
    monkeypatch: pytest.MonkeyPatch, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    import deeplocnet.sim.simulate as sim

    real = sim._chunk

    def broken_on_the_office(lay: Any, *args: Any) -> Any:
        if lay.name == "TA-Office":
            raise ValueError("planted")
        return real(lay, *args)

    monkeypatch.setattr(sim, "_chunk", broken_on_the_office)   # one chunk: run in this process
    out = tmp_path / "d.npz"
    rc = main(["simulate", "--layouts", str(REPO / "sim" / "layouts"), "--samples", "3000", "--jobs", "2",
               "--agreement-pairs", "0", "--out", str(out), "--quiet"])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 3 and len(err) == 1, err
    assert "task TA-Office chunk 0 failed twice: ValueError: planted" in err[0]
    assert list(tmp_path.iterdir()) == []


def test_without_ray_the_cli_says_what_to_install(monkeypatch: pytest.MonkeyPatch,
                                                  capsys: pytest.CaptureFixture[str]) -> None:
    monkeypatch.setitem(sys.modules, "ray", None)      # import ray now raises ImportError
    rc = main(["localize", "--layout", OFFICE[0], "--ini", OFFICE[1], "--trials", "1", "--particles", "50",
               "--mode", "nc", "--executor", "ray"])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1 and err[0].endswith(RAY_MISSING), err


def test_bad_executor_settings_are_refused() -> None:
    with pytest.raises(ValueError, match="--ray-address goes with --executor ray"):
        Executor("local", 2, "10.0.0.1:6379")
    with pytest.raises(ValueError, match="jobs == 0"):
        Executor("local", 0)
    with pytest.raises(ValueError, match="--executor == 'dask'"):
        Executor("dask")
