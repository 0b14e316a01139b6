"""Ray as the engine of compare and campaigns: one task per run, rows as they arrive.

:func:`connect` starts an embedded local cluster (``ray.init(num_cpus=...)``, no dashboard,
quiet logs) or joins an existing one (``--address HOST:PORT``, the head node's GCS address
that ``ray start --head`` prints), after checking that the address answers: Ray itself
would retry an unreachable GCS for about a minute before failing. :func:`run_tasks`
submits one task per item, at most ``max_in_flight`` at a time, and hands each result
to a callback as it arrives (``ray.wait``); a task that raises or whose worker dies
(``RayTaskError``, ``WorkerCrashedError``, ``max_retries=0`` so it is not run again)
gets the row of ``on_error(item, message)``.

Workers start with one BLAS thread each (``OPENBLAS_NUM_THREADS`` etc. set in the job's
runtime environment; variables the user set are kept): numpy's OpenBLAS otherwise starts
one thread per core in every worker, and on the controllers' small matrices those threads
only spin, which made one adaptive-mpc run ~30 % slower alone and several times slower
with two workers on two cores. Drake and fork do not mix, and Ray's workers are separate
processes it starts itself, so nothing forks a process that has loaded Drake.
"""

from __future__ import annotations

import logging
import os
import socket
from collections.abc import Callable, Iterable

from fallctl.errors import ClusterError

BLAS_THREAD_VARIABLES = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")
CONNECT_TIMEOUT_S = 3.0


def default_jobs() -> int:
    """The number of cores this process may use."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


def worker_env() -> dict[str, str]:
    """The workers' environment variables: one BLAS thread unless the user set others."""
    return {k: os.environ.get(k, "1") for k in BLAS_THREAD_VARIABLES}


def check_address(address: str) -> None:
    """Raise ClusterError unless ``HOST:PORT`` (or ``ray://HOST:PORT``) accepts a connection.

    ``auto`` is left to Ray (it reads the address of a cluster started on this machine).
    """
    if address == "auto":
        return
    target = address.split("://", 1)[-1]
    host, sep, port = target.rpartition(":")
    if not sep or not port.isdigit():
        raise ClusterError(f"--address '{address}': expected HOST:PORT (e.g. 10.0.0.5:6379)")
    try:
        with socket.create_connection((host, int(port)), timeout=CONNECT_TIMEOUT_S):
            pass
    except OSError as exc:
        raise ClusterError(
            f"--address '{address}': no Ray cluster answers there ({exc}); start one with "
            "'ray start --head' or leave --address out to run on an embedded local cluster"
        ) from None


def connect(address: str | None = None, num_cpus: int | None = None) -> bool:
    """Start (no ``address``) or join a Ray cluster; True if this call started Ray.

    A Ray already initialised in this process (a notebook's, a test session's) is used as
    it is. ``num_cpus``: the embedded cluster's CPUs (default: this process's cores).
    """
    os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")  # no network here to report to
    import ray

    if ray.is_initialized():
        return False
    options = {
        "include_dashboard": False,
        "logging_level": logging.WARNING,
        "log_to_driver": False,
        "runtime_env": {"env_vars": worker_env()},
    }
    if address is not None:
        check_address(address)
        try:
            ray.init(address=address, **options)
        except (ConnectionError, RuntimeError) as exc:
            raise ClusterError(f"--address '{address}': {exc}") from None
    else:
        ray.init(num_cpus=num_cpus or default_jobs(), **options)
    return True


def cluster_cpus() -> int:
    """The CPUs of the connected cluster (at least 1)."""
    import ray

    return max(1, int(ray.cluster_resources().get("CPU", 1)))


def error_message(exc: BaseException) -> str:
    """A task failure as ``"TypeName: first line"`` (the task's own exception if it raised)."""
    import ray.exceptions

    if isinstance(exc, ray.exceptions.RayTaskError) and exc.cause is not None:
        exc = exc.cause
    text = str(exc).strip().splitlines()
    return f"{type(exc).__name__}: {text[0] if text else ''}"


# Each fall leaves a few MB behind in its worker (measured: a worker's RSS grew from 0.4 to
# 2.3 GB over ~340 falls of the 200-fall campaign), so a worker is replaced after this
# many runs; a fresh one pays ~2 s of imports, under 2 % of 50 falls.
RUNS_PER_WORKER = 50


def run_tasks(
    function: Callable,
    items: Iterable,
    on_batch: Callable[[list[tuple[object, object]]], None],
    on_error: Callable[[object, str], object],
    *,
    max_in_flight: int,
) -> None:
    """Run ``function(item)`` as one Ray task per item; results to ``on_batch`` on arrival.

    ``on_batch([(item, result), ...])`` is called in the driver with the results that
    arrived together (a caller that writes them writes one batch), in completion order;
    ``on_error(item, message)`` is the result of a task that raised or whose worker died.
    """
    import ray

    remote = ray.remote(num_cpus=1, max_retries=0, max_calls=RUNS_PER_WORKER)(function)
    queue = iter(items)
    pending: dict = {}

    def submit() -> None:
        for item in queue:
            pending[remote.remote(item)] = item
            if len(pending) >= max_in_flight:
                return

    submit()
    while pending:
        ray.wait(list(pending), num_returns=1)
        # Everything finished by now, not just the first: one batch per arrival.
        ready, _ = ray.wait(list(pending), num_returns=len(pending), timeout=0)
        batch = []
        for ref in ready:
            item = pending.pop(ref)
            try:
                result = ray.get(ref)
            except ray.exceptions.RayError as exc:
                result = on_error(item, error_message(exc))
            batch.append((item, result))
        on_batch(batch)
        submit()


__all__ = [
    "BLAS_THREAD_VARIABLES",
    "RUNS_PER_WORKER",
    "check_address",
    "cluster_cpus",
    "connect",
    "default_jobs",
    "error_message",
    "run_tasks",
    "worker_env",
]
