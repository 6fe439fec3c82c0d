"""Pure statistics of the report: bootstrap bands, recovery times, forgetting (the tests: ``statistics.py``).

Shapes follow rliable's convention: a score matrix is ``(n_seeds, n_points)``.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = ["bootstrap_band", "first_at_least", "median_iqr", "forgetting"]


def bootstrap_band(scores: ArrayLike, rng: np.random.Generator, n_boot: int = 2000,
                   level: float = 0.95) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """Mean over seeds and its percentile-bootstrap confidence band, per point.

    Parameters
    ----------
    scores
        ``(n_seeds, n_points)`` matrix.

    Returns
    -------
    mean, low, high
        Arrays of shape ``(n_points,)``.
    """
    x = np.asarray(scores, dtype=np.float64)
    idx = rng.integers(0, x.shape[0], (n_boot, x.shape[0]))
    means = x[idx].mean(axis=1)  # (n_boot, n_points)
    alpha = (1.0 - level) / 2.0
    return x.mean(axis=0), np.quantile(means, alpha, axis=0), np.quantile(means, 1.0 - alpha, axis=0)


def first_at_least(epochs: ArrayLike, values: ArrayLike, threshold: float, start: int) -> float:
    """First epoch >= ``start`` whose value reaches ``threshold``, minus ``start``; NaN if never."""
    for e, v in zip(np.asarray(epochs), np.asarray(values)):
        if e >= start and v >= threshold:
            return float(e - start)
    return math.nan


def median_iqr(values: ArrayLike) -> tuple[float, float, float]:
    """Median, 25th and 75th percentiles of the finite values (NaNs if none)."""
    v = np.asarray(values, dtype=np.float64)
    v = v[np.isfinite(v)]
    if v.size == 0:
        return math.nan, math.nan, math.nan
    q1, med, q3 = np.quantile(v, [0.25, 0.5, 0.75])
    return float(med), float(q1), float(q3)


def forgetting(rows: list[dict], mastered: float = 0.9, lost: float = 0.5) -> list[tuple[str, int, int]]:
    """Goals forgotten in a world that did not change: ``(goal, phase, epoch)`` for every goal whose
    test score reached ``mastered`` and later fell below ``lost`` at two consecutive evaluations of the
    same phase (``epoch``: the second of them). ``rows`` are evaluation rows (epoch, phase, goal, score).

    Examples
    --------
    >>> rows = [{"epoch": e, "phase": 0, "goal": "G1", "score": s} for e, s in enumerate([1, 0.2, 0.1, 1])]
    >>> forgetting(rows)
    [('G1', 0, 2)]
    """
    out = []
    series: dict[tuple[str, int], list[tuple[int, float]]] = {}
    for r in sorted(rows, key=lambda r: r["epoch"]):
        series.setdefault((r["goal"], r["phase"]), []).append((r["epoch"], r["score"]))
    for (goal, phase), points in series.items():
        seen_mastery, low_run = False, 0
        for epoch, score in points:
            low_run = low_run + 1 if seen_mastery and score < lost else 0
            seen_mastery |= score >= mastered
            if low_run == 2:
                out.append((goal, phase, epoch))
                break
    return out
