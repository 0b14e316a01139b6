"""Draws of a campaign's varied keys: random, Sobol or Latin hypercube, reproducible from the seed.

Every sampler first draws points u in the unit cube [0, 1)^d (d = number of varied keys),
then maps coordinate i through the inverse CDF of key i's distribution, so the same
points serve every distribution and a quasi-random design stays stratified:

- ``random``: ``numpy.random.default_rng(seed).random((n, d))``;
- ``sobol``: ``scipy.stats.qmc.Sobol(d, scramble=True, seed=seed)`` (scrambled; n need not
  be a power of 2, at the cost of scipy's balance warning, which is silenced here);
- ``latin``: ``scipy.stats.qmc.LatinHypercube(d, seed=seed)``.
"""

from __future__ import annotations

import warnings

import numpy as np
from scipy import stats
from scipy.stats import qmc

from fallctl.app.campaign_spec import CampaignSpec, Distribution
from fallctl.errors import CampaignError


def unit_points(sampler: str, n: int, d: int, seed: int) -> np.ndarray:
    """(n, d) points in [0, 1)^d from ``sampler`` seeded by ``seed``."""
    if d == 0:
        return np.zeros((n, 0))
    if sampler == "random":
        return np.random.default_rng(seed).random((n, d))
    if sampler == "sobol":
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", UserWarning)  # balance of n != 2^m
            return qmc.Sobol(d, scramble=True, seed=seed).random(n)
    if sampler == "latin":
        return qmc.LatinHypercube(d, seed=seed).random(n)
    raise CampaignError(f"unknown sampler '{sampler}'")


def inverse_cdf(dist: Distribution, u: np.ndarray) -> np.ndarray:
    """The values of ``dist`` at the quantiles ``u`` in [0, 1) (the ``ppf``)."""
    u = np.asarray(u, float)
    if dist.kind == "uniform":
        return dist.a + u * (dist.b - dist.a)
    if dist.kind == "loguniform":
        return np.exp(np.log(dist.a) + u * (np.log(dist.b) - np.log(dist.a)))
    lo, hi = dist.bounds
    # Truncated normal: u is mapped into [Phi(lo), Phi(hi)] before the normal's ppf.
    norm = stats.norm(dist.a, dist.b)
    p_lo, p_hi = norm.cdf(lo), norm.cdf(hi)
    values = norm.ppf(p_lo + u * (p_hi - p_lo))
    return np.clip(values, lo, hi)  # ppf round-off only; a no-op inside the bounds


def draw_samples(spec: CampaignSpec) -> list[dict[str, float]]:
    """``spec.samples`` dicts {dotted key: value}, the same for the same spec and seed."""
    keys = list(spec.vary)
    u = unit_points(spec.sampler, spec.samples, len(keys), spec.seed)
    columns = [inverse_cdf(spec.vary[k], u[:, i]) for i, k in enumerate(keys)]
    return [{k: float(col[j]) for k, col in zip(keys, columns, strict=True)} for j in range(len(u))]


def sample_id(index: int) -> str:
    """The sample's identifier in rows and case files: ``s0000``, ``s0001``, ..."""
    return f"s{index:04d}"


__all__ = ["draw_samples", "inverse_cdf", "sample_id", "unit_points"]
