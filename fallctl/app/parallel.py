"""Independent jobs on worker processes, robust to a worker that dies.

Used by :mod:`fallctl.compare`: every (scenario, controller) run is independent, so they go
to a ``concurrent.futures.ProcessPoolExecutor`` with the "spawn" start method (Drake's
threads and fork do not mix).
"""

from __future__ import annotations

import multiprocessing
import os
from collections.abc import Callable, Iterator
from concurrent.futures import ProcessPoolExecutor, as_completed
from concurrent.futures.process import BrokenProcessPool
from contextlib import contextmanager

BLAS_THREAD_VARIABLES = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")
# Jobs per pool: every run_fall with a replay keeps its Meshcat server (one port of
# 7000-7099, its threads) until its process exits, even after gc.collect(), so long-lived
# workers would run out of ports after ~100 runs. Each batch gets fresh processes.
# (max_tasks_per_child > 1 would do it, but deadlocks with a backlog up to Python 3.15b3:
# CPython gh-115634.)
JOBS_PER_POOL = 64


def default_jobs() -> int:
    """The number of cores this process may use."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


@contextmanager
def single_threaded_children() -> Iterator[None]:
    """Within the block, spawned processes start with one BLAS thread each.

    numpy's OpenBLAS otherwise starts one thread per core in every worker; on the
    controllers' small matrices those threads only spin, which made one adaptive-mpc run
    ~30 % slower alone and several times slower with two workers on two cores. A spawned
    child reads the variables when it starts, before it imports numpy; variables the user
    set are kept, and the parent's environment is restored on exit.
    """
    saved = {k: os.environ.get(k) for k in BLAS_THREAD_VARIABLES}
    for k in BLAS_THREAD_VARIABLES:
        os.environ.setdefault(k, "1")
    try:
        yield
    finally:
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


def _pool(n: int) -> ProcessPoolExecutor:
    return ProcessPoolExecutor(max_workers=n, mp_context=multiprocessing.get_context("spawn"))


def run_jobs(
    items: list,
    worker: Callable,
    jobs: int,
    on_done: Callable[[object, object], None],
    on_crash: Callable[[object, BaseException], object],
) -> list:
    """``[worker(item) for item in items]`` on ``jobs`` spawned processes.

    ``on_done(item, result)`` is called in the parent as each job finishes (in completion
    order). A job whose call raises in the parent (an exception the worker let through, a
    result that does not unpickle) gets ``on_crash(item, exc)`` as its result. A worker
    process that dies (a crash, not an exception) breaks the whole pool and fails every
    unfinished job with it: those are then re-run one at a time, each in a fresh
    one-process pool, so that only the job that kills its process gets ``on_crash``.
    Jobs go to pools of fresh processes by batches of ``JOBS_PER_POOL``. Returns the
    results in ``items`` order.
    """
    results: list = [None] * len(items)
    left = []

    def finish(i, result):
        results[i] = result
        on_done(items[i], result)

    with single_threaded_children():
        for start in range(0, len(items), JOBS_PER_POOL):
            batch = range(start, min(start + JOBS_PER_POOL, len(items)))
            with _pool(max(1, min(jobs, len(batch)))) as pool:
                futures = {pool.submit(worker, items[i]): i for i in batch}
                for future in as_completed(futures):
                    i = futures[future]
                    try:
                        result = future.result()
                    except BrokenProcessPool:
                        left.append(i)
                        continue
                    except Exception as exc:  # noqa: BLE001 - one job's failure is its result
                        result = on_crash(items[i], exc)
                    finish(i, result)
        for i in sorted(left):
            with _pool(1) as pool:
                try:
                    result = pool.submit(worker, items[i]).result()
                except Exception as exc:  # noqa: BLE001 - BrokenProcessPool: this job crashed
                    result = on_crash(items[i], exc)
            finish(i, result)
    return results


__all__ = [
    "BLAS_THREAD_VARIABLES",
    "JOBS_PER_POOL",
    "default_jobs",
    "run_jobs",
    "single_threaded_children",
]
