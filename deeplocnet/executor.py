"""One seam for the task maps of the sweeps: local processes (default) or a Ray cluster.

    from deeplocnet.executor import Executor, add_arguments, run_tasks
    add_arguments(parser)                                   # --executor local|ray, --ray-address
    ex = Executor.from_args(args)                           # with the command's own --jobs
    results = run_tasks(work, args_list, ex, ids=names, init=setup, init_args=(shared,))

``run_tasks`` calls ``init(*init_args)`` once per worker process (the
driver itself when ``jobs == 1`` on the local executor), then ``fn(arg)`` for
each task, and returns the results in task order, whatever the order of
completion. Tasks carry their own seeds (the callers derive them from the
run's seed and the task id), so results do not depend on the executor or on
the number of workers. A task that raises is run once more; if it fails
again the run stops with :class:`TaskFailed`, naming the task. One progress
bar (``deeplocnet.progress``) counts the tasks, or their ``weights``.

``local``: ``jobs`` processes (fork on Linux), or this process for one job.
``ray``: tasks on ``ray_address`` (``ray start --head`` prints it), or on a
local Ray started for the run with ``jobs`` CPUs and shut down at exit (its
workers with the driver's BLAS thread count, :func:`ray_init_kwargs`); an
already initialised Ray (a test's) is used as it is. Functions and their
arguments are pickled: they must be importable on the workers (the package
installed there), and file paths must name files every node can read.

A leaf like ``progress``: the standard library only (Ray is imported lazily,
inside the Ray path), so every folder but the runtime may use it.
"""

from __future__ import annotations

import argparse
import atexit
import logging
import multiprocessing as mp
import os
import sys
import uuid
from collections.abc import Callable, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass
from typing import Any, TypeVar

__all__ = ["EXECUTORS", "Executor", "TaskFailed", "add_arguments", "blas_threads", "ray_init_kwargs",
           "run_tasks"]

EXECUTORS = ("local", "ray")
RAY_MISSING = '--executor ray needs Ray: pip install -e ".[distributed]"'
LOCAL_RAY_OBJECT_STORE_BYTES = 512 * 1024**2    # a local Ray on a shared box; results leave it at once

A = TypeVar("A")
R = TypeVar("R")


class TaskFailed(RuntimeError):
    """A task raised twice (the first run and its retry), or its worker pool broke (a worker
    died or the initializer raised: no retry, the task named is the first one to surface it);
    ``task_id`` names it."""

    def __init__(self, task_id: str, cause: BaseException, *, why: str = "failed twice") -> None:
        text = str(cause).strip().splitlines()
        super().__init__(f"task {task_id} {why}: {type(cause).__name__}: "
                         f"{text[0] if text else '(no message)'}")
        self.task_id = task_id


@dataclass(frozen=True)
class Executor:
    """Where the tasks run: ``kind`` local or ray, ``jobs`` workers, ``ray_address`` of a cluster."""

    kind: str = "local"
    jobs: int = 1
    ray_address: str | None = None

    def __post_init__(self) -> None:
        if self.kind not in EXECUTORS:
            raise ValueError(f"--executor == {self.kind!r}, must be one of {', '.join(EXECUTORS)}")
        if not (isinstance(self.jobs, int) and self.jobs >= 1):
            raise ValueError(f"jobs == {self.jobs!r}, must be an integer >= 1")
        if self.ray_address is not None and self.kind != "ray":
            raise ValueError("--ray-address goes with --executor ray")

    @classmethod
    def from_args(cls, args: argparse.Namespace, jobs: int | None = None) -> Executor:
        """From ``--executor``, ``--ray-address`` and ``jobs`` (default: the command's ``--jobs``, else 1)."""
        n = jobs if jobs is not None else getattr(args, "jobs", None)
        return cls(kind=getattr(args, "executor", "local"), jobs=1 if n is None else n,
                   ray_address=getattr(args, "ray_address", None))

    def describe(self) -> str:
        """Where the tasks ran, for reports: '2 processes', 'Ray at ADDR', 'a local Ray of 2 CPUs'."""
        if self.kind == "local":
            return f"{self.jobs} process{'es' if self.jobs > 1 else ''}"
        return f"Ray at {self.ray_address}" if self.ray_address else f"a local Ray of {self.jobs} CPUs"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """``--executor`` and ``--ray-address`` (the command keeps its own ``--jobs``)."""
    parser.add_argument("--executor", choices=EXECUTORS, default="local",
                        help="where the tasks run: local processes (--jobs) or Ray (docs/SCALING.md)")
    parser.add_argument("--ray-address", default=None, metavar="ADDR",
                        help="with --executor ray: the cluster's address (default: a local Ray "
                             "with --jobs CPUs, started for the run)")


def run_tasks(
    fn: Callable[[A], R], args: Sequence[A], executor: Executor | None = None, *,
    ids: Sequence[str] | None = None, init: Callable[..., None] | None = None,
    init_args: tuple[Any, ...] = (), progress: bool = True, desc: str = "", unit: str = "task",
    weights: Sequence[int] | None = None,
) -> list[R]:
    """``[fn(a) for a in args]`` on ``executor`` (module docstring); raises :class:`TaskFailed`."""
    ex = executor or Executor()
    names = [str(i) for i in range(len(args))] if ids is None else [str(i) for i in ids]
    sizes = [1] * len(args) if weights is None else [int(w) for w in weights]
    if len(names) != len(args) or len(sizes) != len(args):
        raise ValueError(f"{len(args)} tasks, {len(names)} ids and {len(sizes)} weights")
    if not progress:
        return _dispatch(fn, args, names, ex, init, init_args, lambda i: None)
    from deeplocnet.progress import bar

    with bar(total=sum(sizes), desc=desc, unit=unit) as b:
        return _dispatch(fn, args, names, ex, init, init_args, lambda i: b.update(sizes[i]))


def _dispatch(fn: Callable[[A], R], args: Sequence[A], names: list[str], ex: Executor,
              init: Callable[..., None] | None, init_args: tuple[Any, ...],
              done: Callable[[int], None]) -> list[R]:
    if ex.kind == "ray":
        return _on_ray(fn, args, names, ex, init, init_args, done)
    if ex.jobs == 1 or len(args) <= 1:
        return _in_process(fn, args, names, init, init_args, done)
    return _on_processes(fn, args, names, ex.jobs, init, init_args, done)


def _in_process(fn: Callable[[A], R], args: Sequence[A], names: list[str],
                init: Callable[..., None] | None, init_args: tuple[Any, ...],
                done: Callable[[int], None]) -> list[R]:
    if init is not None:
        init(*init_args)
    out: list[R] = []
    for i, a in enumerate(args):
        try:
            out.append(fn(a))
        except Exception:
            try:
                out.append(fn(a))
            except Exception as exc:
                raise TaskFailed(names[i], exc) from exc
        done(i)
    return out


def _on_processes(fn: Callable[[A], R], args: Sequence[A], names: list[str], jobs: int,
                  init: Callable[..., None] | None, init_args: tuple[Any, ...],
                  done: Callable[[int], None]) -> list[R]:
    ctx = mp.get_context("fork" if sys.platform.startswith("linux") else "spawn")
    out: dict[int, R] = {}
    with ProcessPoolExecutor(max_workers=jobs, mp_context=ctx, initializer=init,
                             initargs=init_args) as pool:
        pending: dict[Future[R], tuple[int, int]] = {pool.submit(fn, a): (i, 0) for i, a in enumerate(args)}
        while pending:
            finished, _ = wait(pending, return_when=FIRST_COMPLETED)
            for fut in finished:
                i, tries = pending.pop(fut)
                try:
                    out[i] = fut.result()
                except Exception as exc:
                    if tries == 0 and not isinstance(exc, BrokenProcessPool):  # a dead worker: no pool left
                        pending[pool.submit(fn, args[i])] = (i, 1)
                        continue
                    pool.shutdown(wait=True, cancel_futures=True)
                    broken = isinstance(exc, BrokenProcessPool)
                    raise TaskFailed(names[i], exc, why="lost its worker pool (a worker died or the "
                                     "initializer failed)" if broken else "failed twice") from exc
                done(i)
    return [out[i] for i in range(len(args))]


# ----------------------------------------------------------------------------- ray

_RAY_SETUP: str | None = None   # on a Ray worker: the run whose init this process has done


def _ray_task(run: str, setup: list[Any], fn: Callable[[Any], Any], arg: Any) -> Any:
    """On a Ray worker: the run's init once per process (``setup`` holds its object ref), then ``fn``."""
    global _RAY_SETUP
    if _RAY_SETUP != run:
        import ray

        init, init_args = ray.get(setup[0])
        if init is not None:
            init(*init_args)
        _RAY_SETUP = run
    return fn(arg)


def blas_threads() -> int:
    """The thread count this process's OpenBLAS uses (its variables in its order, else the CPUs)."""
    for name in ("OPENBLAS_NUM_THREADS", "GOTO_NUM_THREADS", "OMP_NUM_THREADS"):
        value = os.environ.get(name, "")
        if value.isdigit() and int(value) > 0:
            return int(value)
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1


def ray_init_kwargs(ex: Executor) -> dict[str, Any]:
    """What :func:`run_tasks` passes to ``ray.init`` when no Ray is running.

    The workers get the driver's BLAS thread count: OpenBLAS splits some
    products by thread, so numpy's last bits depend on it (Ray's default is one
    thread per task), and results would differ from a local run.
    """
    n = str(blas_threads())
    env = {"env_vars": {v: n for v in ("OPENBLAS_NUM_THREADS", "GOTO_NUM_THREADS", "OMP_NUM_THREADS")}}
    kwargs: dict[str, Any] = {"logging_level": logging.WARNING, "runtime_env": env}
    if ex.ray_address:
        return {**kwargs, "address": ex.ray_address}
    return {**kwargs, "num_cpus": ex.jobs, "include_dashboard": False,
            "object_store_memory": LOCAL_RAY_OBJECT_STORE_BYTES}


def _ray(ex: Executor) -> Any:
    try:
        import ray
    except ImportError:
        raise ModuleNotFoundError(RAY_MISSING) from None
    if not ray.is_initialized():
        ray.init(**ray_init_kwargs(ex))
        atexit.register(ray.shutdown)
    return ray


def _on_ray(fn: Callable[[A], R], args: Sequence[A], names: list[str], ex: Executor,
            init: Callable[..., None] | None, init_args: tuple[Any, ...],
            done: Callable[[int], None]) -> list[R]:
    ray = _ray(ex)
    # our own retry, the same on both executors (Ray's would also retry a worker that died)
    remote = ray.remote(_ray_task).options(num_cpus=1, max_retries=0, retry_exceptions=False)
    run, setup = uuid.uuid4().hex, [ray.put((init, init_args))]   # in a list: not resolved per task
    pending = {remote.remote(run, setup, fn, a): (i, 0) for i, a in enumerate(args)}
    out: dict[int, R] = {}
    while pending:
        ready, _ = ray.wait(list(pending), num_returns=1)
        i, tries = pending.pop(ready[0])
        try:
            out[i] = ray.get(ready[0])
        except Exception as exc:
            if tries == 0:
                pending[remote.remote(run, setup, fn, args[i])] = (i, 1)
                continue
            for ref in pending:
                ray.cancel(ref)
            cause = getattr(exc, "cause", None)
            raise TaskFailed(names[i], cause if isinstance(cause, BaseException) else exc) from None
        done(i)
    return [out[i] for i in range(len(args))]
