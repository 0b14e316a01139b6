"""One BLAS thread for the closed loop: the 5 ms tick must not wait on BLAS workers.

numpy and scipy each ship their own OpenBLAS, multithreaded by default. The whole-body
QP's products (79 x 100 matrices) are above OpenBLAS's threading threshold, so every tick
wakes worker threads; on a 2-core machine shared with other processes those workers wait
for a core. Replaying the 402 recorded ticks of the wall fall (``benchmarks/bench_wbqp.py``,
one core, machine under load) the tick took 2.47 ms median / 28.1 ms p99 with the default
threads and 1.43 / 3.72 ms with one thread; the 3 s adaptive-mpc fall went from a
real-time factor of 0.24 to 0.5 (``fallctl simulate``). The loop's matrices are far too
small to gain from a second thread, so the diagram asks for one.
"""

from __future__ import annotations

import ctypes
from pathlib import Path

# Names of the set-threads entry point in the OpenBLAS builds numpy and scipy ship.
_SETTERS = (
    "scipy_openblas_set_num_threads64_",
    "scipy_openblas_set_num_threads",
    "openblas_set_num_threads64_",
    "openblas_set_num_threads",
)


def loaded_openblas_libraries() -> list[str]:
    """Paths of the OpenBLAS shared libraries mapped into this process (Linux only)."""
    import scipy.linalg.lapack  # noqa: F401  (loads scipy's OpenBLAS too)

    maps = Path("/proc/self/maps")
    if not maps.exists():
        return []
    paths = {line.split()[-1] for line in maps.read_text().splitlines() if "openblas" in line}
    return sorted(p for p in paths if p.startswith("/"))


def limit_blas_threads(n_threads: int = 1) -> list[str]:
    """Set every loaded OpenBLAS to ``n_threads`` threads; return the libraries changed.

    A process-wide setting, like ``OPENBLAS_NUM_THREADS`` but effective after numpy is
    imported. Libraries without a known entry point are left alone (an empty list on a
    platform without ``/proc/self/maps``).
    """
    changed = []
    for path in loaded_openblas_libraries():
        lib = ctypes.CDLL(path)
        for name in _SETTERS:
            setter = getattr(lib, name, None)
            if setter is not None:
                setter(ctypes.c_int(n_threads))
                changed.append(path)
                break
    return changed


__all__ = ["limit_blas_threads", "loaded_openblas_libraries"]
