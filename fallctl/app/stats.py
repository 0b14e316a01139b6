"""Statistics of a campaign: Wilson intervals, Newcombe's paired difference, ECDFs.

Success is binary per run, so a controller's success rate over n samples is a binomial
proportion, and two controllers run on the same samples give *paired* proportions:

- :func:`wilson_interval`: the Wilson score interval (Wilson 1927), which keeps its
  coverage near 95 % for small n and rates near 0 or 1, where the Wald interval
  p +- z sqrt(p (1 - p) / n) collapses to a point;
- :func:`paired_difference`: Newcombe's interval for the difference of paired
  proportions (Newcombe 1998, Stat. Med. 17:2635, method 10): the two Wilson intervals
  combined by "square and add", corrected by the phi correlation of the 2 x 2 table of
  paired outcomes (with Newcombe's continuity correction of phi). It uses the pairing,
  which an interval for independent samples would waste: two controllers that fail on
  the same hard samples differ less than their two rates' intervals suggest.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import stats

from fallctl.errors import CampaignError

Z95 = float(stats.norm.ppf(0.975))  # 1.959964: two-sided 95 %


def wilson_interval(successes: int, n: int, z: float = Z95) -> tuple[float, float]:
    """Wilson score interval (low, high) of a proportion ``successes / n``.

    (x + z^2/2) / (n + z^2) +- z sqrt(x (n - x) / n + z^2 / 4) / (n + z^2); (nan, nan)
    for n = 0. ``z``: the normal quantile (1.96 for 95 %).
    """
    if n == 0:
        return math.nan, math.nan
    if not 0 <= successes <= n:
        raise CampaignError(f"successes = {successes} outside [0, n = {n}]")
    z2 = z * z
    centre = (successes + z2 / 2) / (n + z2)
    half = z * math.sqrt(successes * (n - successes) / n + z2 / 4) / (n + z2)
    return max(0.0, centre - half), min(1.0, centre + half)


@dataclass(frozen=True)
class PairedDifference:
    """p1 - p2 of two controllers on the same n samples, with its interval [1].

    ``both``, ``only_1``, ``only_2``, ``neither``: the 2 x 2 table of paired outcomes
    (a, b, c, d in Newcombe's notation).
    """

    n: int
    both: int
    only_1: int
    only_2: int
    neither: int
    difference: float
    low: float
    high: float


def _phi(a: int, b: int, c: int, d: int) -> float:
    """The 2 x 2 table's phi with Newcombe's continuity correction (0 for a zero margin)."""
    n = a + b + c + d
    margins = (a + b) * (c + d) * (a + c) * (b + d)
    if margins == 0:
        return 0.0
    ad_bc = a * d - b * c
    corrected = ad_bc - n / 2 if ad_bc > n / 2 else (ad_bc if ad_bc < 0 else 0.0)
    return corrected / math.sqrt(margins)


def paired_difference(success_1, success_2, z: float = Z95) -> PairedDifference:
    """Newcombe's interval of p1 - p2 from paired boolean outcomes (method 10).

    ``success_1[i]``, ``success_2[i]``: the outcomes of the two controllers on sample i.
    With (l_k, u_k) the Wilson interval of p_k and phi the corrected correlation,
    low = D - sqrt((p1 - l1)^2 - 2 phi (p1 - l1)(u2 - p2) + (u2 - p2)^2) and
    high = D + sqrt((p2 - l2)^2 - 2 phi (p2 - l2)(u1 - p1) + (u1 - p1)^2).
    """
    s1 = np.asarray(success_1, bool)
    s2 = np.asarray(success_2, bool)
    if s1.shape != s2.shape:
        raise CampaignError(f"paired outcomes of different lengths: {s1.shape} and {s2.shape}")
    n = len(s1)
    a = int(np.sum(s1 & s2))
    b = int(np.sum(s1 & ~s2))
    c = int(np.sum(~s1 & s2))
    d = n - a - b - c
    if n == 0:
        return PairedDifference(0, 0, 0, 0, 0, math.nan, math.nan, math.nan)
    p1, p2 = (a + b) / n, (a + c) / n
    l1, u1 = wilson_interval(a + b, n, z)
    l2, u2 = wilson_interval(a + c, n, z)
    phi = _phi(a, b, c, d)
    low_sq = (p1 - l1) ** 2 - 2 * phi * (p1 - l1) * (u2 - p2) + (u2 - p2) ** 2
    high_sq = (p2 - l2) ** 2 - 2 * phi * (p2 - l2) * (u1 - p1) + (u1 - p1) ** 2
    diff = p1 - p2
    low = max(-1.0, diff - math.sqrt(max(low_sq, 0.0)))
    high = min(1.0, diff + math.sqrt(max(high_sq, 0.0)))
    return PairedDifference(n, a, b, c, d, diff, low, high)


def ecdf(values) -> tuple[np.ndarray, np.ndarray]:
    """Empirical CDF of the finite values: sorted x and F(x_i) = i / n, n their count.

    Non-finite values (NaN: a run that never came to rest) are left out of x and n; the
    caller says how many there were.
    """
    x = np.asarray(values, float)
    x = np.sort(x[np.isfinite(x)])
    return x, np.arange(1, len(x) + 1) / max(len(x), 1)


__all__ = ["Z95", "PairedDifference", "ecdf", "paired_difference", "wilson_interval"]
