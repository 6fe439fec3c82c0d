"""The report's statistical tests and interval estimates (scipy), as reviewers of few-seed RL comparisons
expect them (Agarwal et al. 2021, "Deep RL at the edge of the statistical precipice", the rliable library):

- :func:`rank_test`: two-sided Mann-Whitney test by exact permutation (Monte Carlo when the sample is too
  large to enumerate), on mid-ranks, so ties (seeds that never reached a threshold) are handled exactly;
- :func:`probability_of_improvement`: P(X better than Y), ties counting one half, with a bootstrap CI;
- :func:`iqm_band`: interquartile mean over runs x tasks with stratified-bootstrap CIs, per point;
- :func:`discovery_curve` and :func:`logrank_p`: time-to-discovery as censored data (a goal never found is
  right-censored at the run's end, not ranked): Kaplan-Meier cumulative discovery and the log-rank test.

Every function that resamples takes its own generator: the report's numbers are reproducible.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy import stats

__all__ = ["rank_test", "probability_of_improvement", "iqm", "iqm_band", "discovery_curve", "km_median",
           "logrank_p"]

EXACT_LIMIT = 200_000  #: at most this many distinct splits are enumerated (10 vs 10 seeds: 184,756)


def rank_test(x: ArrayLike, y: ArrayLike, rng: np.random.Generator, n_resamples: int = 100_000) -> float:
    """Two-sided p-value of the Mann-Whitney U statistic under the permutation null (NaN if a side is empty).

    The pooled values are mid-ranked once; the statistic is the rank sum of ``x``. All splits of the pooled
    sample are enumerated when there are at most :data:`EXACT_LIMIT` of them, else ``n_resamples`` random ones.
    """
    a, b = np.asarray(x, dtype=np.float64), np.asarray(y, dtype=np.float64)
    if a.size == 0 or b.size == 0:
        return math.nan
    ranks = stats.rankdata(np.concatenate((a, b)))
    if np.all(ranks == ranks[0]):  # every value tied: no evidence either way
        return 1.0
    exact = math.comb(a.size + b.size, a.size) <= EXACT_LIMIT
    result = stats.permutation_test((ranks[:a.size], ranks[a.size:]), lambda u, v, axis: np.sum(u, axis=axis),
                                    permutation_type="independent", vectorized=True, alternative="two-sided",
                                    n_resamples=np.inf if exact else n_resamples, random_state=rng)
    return float(result.pvalue)


def _improvement(x: NDArray[np.float64], y: NDArray[np.float64]) -> NDArray[np.float64]:
    """P(x_i < y_j) + 0.5 P(x_i = y_j) over all pairs, along the last two axes (lower is better)."""
    diff = x[..., :, None] - y[..., None, :]
    return (diff < 0).mean(axis=(-2, -1)) + 0.5 * (diff == 0).mean(axis=(-2, -1))


def probability_of_improvement(x: ArrayLike, y: ArrayLike, rng: np.random.Generator, lower_is_better: bool = True,
                               n_boot: int = 2000, level: float = 0.95) -> tuple[float, float, float]:
    """The probability that a random run of X does better than a random run of Y (rliable's "probability
    of improvement", the Mann-Whitney U divided by n_x n_y), and its percentile-bootstrap CI; each sample
    is resampled on its own (two strata). NaNs when a sample is empty."""
    a, b = np.asarray(x, dtype=np.float64), np.asarray(y, dtype=np.float64)
    if a.size == 0 or b.size == 0:
        return math.nan, math.nan, math.nan
    if not lower_is_better:
        a, b = -a, -b
    boot = _improvement(a[rng.integers(0, a.size, (n_boot, a.size))], b[rng.integers(0, b.size, (n_boot, b.size))])
    alpha = (1.0 - level) / 2.0
    return float(_improvement(a, b)), float(np.quantile(boot, alpha)), float(np.quantile(boot, 1.0 - alpha))


def iqm(values: ArrayLike, axis: int | None = None) -> NDArray[np.float64] | float:
    """Interquartile mean: the mean of the middle 50% (25% trimmed from each end)."""
    return stats.trim_mean(np.asarray(values, dtype=np.float64), 0.25, axis=axis)


def iqm_band(scores: ArrayLike, rng: np.random.Generator, n_boot: int = 2000, level: float = 0.95
             ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """IQM over runs x tasks per point, with a stratified-bootstrap CI (runs resampled within each task).

    Parameters
    ----------
    scores
        ``(n_seeds, n_tasks, n_points)``; NaN where a task is absent at a point (the same for every seed).

    Returns
    -------
    iqm, low, high
        Arrays of shape ``(n_points,)``; NaN at a point with no task.
    """
    s = np.asarray(scores, dtype=np.float64)
    n_seeds, n_tasks, n_points = s.shape
    idx = rng.integers(0, n_seeds, (n_boot, n_seeds, n_tasks))
    boot = s[idx, np.arange(n_tasks)[None, None, :], :]  # (n_boot, n_seeds, n_tasks, n_points)
    alpha = (1.0 - level) / 2.0
    out = np.full((3, n_points), np.nan)
    for k in range(n_points):
        present = np.all(np.isfinite(s[:, :, k]), axis=0)
        if not present.any():
            continue
        samples = iqm(boot[:, :, present, k].reshape(n_boot, -1), axis=1)
        out[:, k] = iqm(s[:, present, k].ravel()), np.quantile(samples, alpha), np.quantile(samples, 1 - alpha)
    return out[0], out[1], out[2]


def _censored(found: list[float | None], end: float) -> stats.CensoredData:
    events = [float(v) for v in found if v is not None]
    return stats.CensoredData(uncensored=events, right=[float(end)] * (len(found) - len(events)))


def discovery_curve(found: list[float | None], end: float) -> tuple[list[float], list[float]]:
    """Kaplan-Meier cumulative discovery: the share of runs that discovered the goal by each epoch, from
    discovery epochs (None: never, right-censored at ``end``). Returns the step points ``(epochs, share)``
    starting at ``(0, 0)``."""
    if not any(v is not None for v in found):
        return [0.0, float(end)], [0.0, 0.0]
    cdf = stats.ecdf(_censored(found, end)).cdf
    times, shares = [0.0], [0.0]
    for t, p in zip(cdf.quantiles, cdf.probabilities):
        if t <= end:
            times.append(float(t))
            shares.append(float(p))
    return times, shares


def km_median(found: list[float | None], end: float) -> float:
    """The Kaplan-Meier median discovery epoch; NaN when fewer than half the runs are known to have found it."""
    times, shares = discovery_curve(found, end)
    return next((t for t, p in zip(times, shares) if p >= 0.5), math.nan)


def logrank_p(x: list[float | None], y: list[float | None], end: float) -> float:
    """Two-sided log-rank p-value of two samples of discovery epochs (None: censored at ``end``); NaN when
    neither sample holds a discovery (nothing to compare), 1 when the samples cannot differ (no variance)."""
    if not any(v is not None for v in [*x, *y]) or not x or not y:
        return math.nan
    with np.errstate(invalid="ignore", divide="ignore"):  # no variance (every run found it at one epoch)
        p = float(stats.logrank(_censored(x, end), _censored(y, end)).pvalue)
    return p if math.isfinite(p) else 1.0
