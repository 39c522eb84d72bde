"""Confidence intervals for success rates (pure numpy).

* :func:`wilson_interval`: the Wilson score interval for one binomial proportion
  (Wilson 1927; method 3 of Newcombe, Stat. Med. 17:857, 1998). It stays inside [0, 1]
  and behaves well at 0/n and n/n, where the normal (Wald) interval collapses.
* :func:`newcombe_interval`: the interval for a difference of two independent
  proportions built from the two Wilson intervals (method 10 of Newcombe, Stat. Med.
  17:873, 1998). Used for the point-mass -> JSBSim transfer gap.

Both accept scalars or numpy arrays (broadcast together). Zero trials give NaN bounds:
there is no information, and a plot should show no whisker rather than [0, 1].
"""

from __future__ import annotations

from statistics import NormalDist

import numpy as np
from numpy.typing import ArrayLike

__all__ = ["z_value", "proportion", "wilson_interval", "newcombe_interval"]


def z_value(confidence: float = 0.95) -> float:
    """Two-sided standard-normal quantile, e.g. 1.959964 for ``confidence=0.95``."""
    if not 0.0 < confidence < 1.0:
        raise ValueError(f"confidence={confidence!r} must lie strictly between 0 and 1, e.g. 0.95")
    return NormalDist().inv_cdf(0.5 + confidence / 2.0)


def _counts(successes: ArrayLike, trials: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
    s = np.asarray(successes, dtype=float)
    n = np.asarray(trials, dtype=float)
    s, n = np.broadcast_arrays(s, n)
    if np.any(n < 0) or np.any(s < 0) or np.any(s > n):
        raise ValueError(f"need 0 <= successes <= trials, got successes={successes!r}, trials={trials!r}")
    return s, n


def _out(x: np.ndarray) -> np.ndarray | float:
    return float(x) if x.ndim == 0 else x


def proportion(successes: ArrayLike, trials: ArrayLike) -> np.ndarray | float:
    """``successes / trials``, NaN where ``trials == 0``."""
    s, n = _counts(successes, trials)
    with np.errstate(invalid="ignore", divide="ignore"):
        return _out(np.where(n > 0, s / np.where(n > 0, n, 1.0), np.nan))


def wilson_interval(
    successes: ArrayLike, trials: ArrayLike, confidence: float = 0.95
) -> tuple[np.ndarray | float, np.ndarray | float]:
    """Wilson score interval ``(low, high)`` for ``successes`` out of ``trials``.

    ``low = (p + z^2/2n - z sqrt(p(1-p)/n + z^2/4n^2)) / (1 + z^2/n)`` and ``high`` with
    ``+``. Returns floats for scalar input and arrays for array input; NaN where
    ``trials == 0``. Example: 0/10 -> (0, 0.2775); 81/263 -> (0.2553, 0.3662).
    """
    s, n = _counts(successes, trials)
    z = z_value(confidence)
    safe_n = np.where(n > 0, n, 1.0)
    p = s / safe_n
    z2n = z * z / safe_n
    centre = (p + z2n / 2.0) / (1.0 + z2n)
    half = z / (1.0 + z2n) * np.sqrt(np.maximum(p * (1.0 - p) / safe_n + z2n / (4.0 * safe_n), 0.0))
    low = np.where(n > 0, np.clip(centre - half, 0.0, 1.0), np.nan)
    high = np.where(n > 0, np.clip(centre + half, 0.0, 1.0), np.nan)
    # Exact ends: 0 successes -> low is 0, all successes -> high is 1 (no rounding noise).
    low = np.where((n > 0) & (s == 0), 0.0, low)
    high = np.where((n > 0) & (s == n), 1.0, high)
    return _out(low), _out(high)


def newcombe_interval(
    successes_a: ArrayLike,
    trials_a: ArrayLike,
    successes_b: ArrayLike,
    trials_b: ArrayLike,
    confidence: float = 0.95,
) -> tuple[np.ndarray | float, np.ndarray | float, np.ndarray | float]:
    """Difference ``p_a - p_b`` of two independent proportions and its Newcombe interval.

    Returns ``(difference, low, high)`` with ``low = d - sqrt((p_a - l_a)^2 + (u_b - p_b)^2)``
    and ``high = d + sqrt((u_a - p_a)^2 + (p_b - l_b)^2)``, where ``(l, u)`` are the Wilson
    intervals. NaN where either side has zero trials. Example: 56/70 vs 48/80 ->
    (0.2, 0.0524, 0.3339).
    """
    pa, pb = proportion(successes_a, trials_a), proportion(successes_b, trials_b)
    la, ua = wilson_interval(successes_a, trials_a, confidence)
    lb, ub = wilson_interval(successes_b, trials_b, confidence)
    pa, pb, la, ua, lb, ub = (np.asarray(v, dtype=float) for v in (pa, pb, la, ua, lb, ub))
    d = pa - pb
    low = d - np.sqrt((pa - la) ** 2 + (ub - pb) ** 2)
    high = d + np.sqrt((ua - pa) ** 2 + (pb - lb) ** 2)
    return _out(d), _out(low), _out(high)
