"""95 % intervals of a rate and of a mean, for every layer that documents one: the Wilson score
interval of a success rate (scipy's ``binomtest(...).proportion_ci(method="wilson")``) and the
percentile-bootstrap interval of a mean (``scipy.stats.bootstrap``, 2000 resamples from a fixed
seed, so the same values give the same interval every time). The reports' cells are built on
these in ``eval.intervals``; the training studies (``training.dataset``, ``training.held_out``)
use them directly."""

from __future__ import annotations

import numpy as np

LEVEL = 0.95
RESAMPLES = 2000


def rounded(interval, digits: int = 4) -> list[float] | None:
    """An interval as a rounded list for a JSON report (None stays None)."""
    return None if interval is None else [round(float(v), digits) for v in interval]


def wilson(successes: int, n: int, level: float = LEVEL) -> tuple[float, float] | None:
    """The Wilson score interval of a rate ``successes / n`` (None for n = 0)."""
    if n <= 0:
        return None
    from scipy.stats import binomtest

    ci = binomtest(int(successes), int(n)).proportion_ci(confidence_level=level, method="wilson")
    return float(ci.low), float(ci.high)


def bootstrap_mean(values, level: float = LEVEL, seed: int = 0) -> tuple[float, float] | None:
    """A percentile-bootstrap interval of the mean of the finite ``values`` (None if there are none;
    the single value twice if there is one; the value twice if they are all equal)."""
    # sorted: the interval depends on the values, not on the order the episodes finished in
    v = np.sort(np.asarray([x for x in values if x is not None and np.isfinite(x)], dtype=np.float64))
    if len(v) == 0:
        return None
    if len(v) == 1 or np.all(v == v[0]):
        return float(v[0]), float(v[0])
    from scipy.stats import bootstrap

    res = bootstrap((v,), np.mean, confidence_level=level, n_resamples=RESAMPLES, method="percentile",
                    random_state=np.random.default_rng(seed))
    return float(res.confidence_interval.low), float(res.confidence_interval.high)


def bootstrap_stat(rows, stat, level: float = LEVEL, seed: int = 0) -> tuple[float, float] | None:
    """A bias-corrected and accelerated (BCa) bootstrap interval of ``stat(rows)``, the rows (windows,
    episodes, or paired rows of several policies) resampled together: for a statistic that is not a
    plain mean (a ratio of norms or of mean differences, a median), whose percentile interval can
    miss the value itself. None for fewer than two rows or where the resampled statistic is not
    finite (a ratio whose divisor can reach 0)."""
    rows = np.asarray(rows, dtype=np.float64)
    if len(rows) < 2:
        return None
    from scipy.stats import bootstrap

    value = stat(rows)
    if not np.isfinite(value):
        return None
    if np.all(rows == rows[0]):
        return float(value), float(value)
    with np.errstate(divide="ignore", invalid="ignore"):
        res = bootstrap((np.arange(len(rows)),), lambda i: stat(rows[np.asarray(i, dtype=int)]), vectorized=False,
                        confidence_level=level, n_resamples=RESAMPLES, method="BCa",
                        random_state=np.random.default_rng(seed))
    lo, hi = float(res.confidence_interval.low), float(res.confidence_interval.high)
    return (lo, hi) if np.isfinite(lo) and np.isfinite(hi) else None
