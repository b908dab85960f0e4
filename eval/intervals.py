"""95 % intervals for the report's rates and means, as cells and per summary column: Wilson score
intervals for a success rate and percentile-bootstrap intervals for a mean (``grlsnam.intervals``,
2000 resamples from a fixed seed, so a report is the same every time it is written from the same
episodes). A documented number carries its interval so that a run
on another machine (the ulp probe: rounding alone changes almost every episode, and it can flip an
ending) can be judged against it instead of against its last digit."""

from __future__ import annotations

import numpy as np

from grlsnam.intervals import bootstrap_mean, wilson  # noqa: F401 (the reports and studies import them from here)


def fmt_interval(value, interval, digits: int = 2) -> str:
    """``0.93 [0.78, 0.98]``; an em dash where there is no value."""
    if value is None:
        return "—"
    if interval is None:
        return f"{value:.{digits}f}"
    return f"{value:.{digits}f} [{interval[0]:.{digits}f}, {interval[1]:.{digits}f}]"


def rate_cell(successes: int, n: int, digits: int = 2, percent: bool = False) -> str:
    """A rate with its Wilson interval (as a percentage with ``percent``)."""
    if n <= 0:
        return "—"
    k = 100.0 if percent else 1.0
    lo, hi = wilson(successes, n)
    return fmt_interval(k * successes / n, (k * lo, k * hi), digits)


def mean_cell(values, digits: int = 2) -> str:
    """A mean of the finite values with its bootstrap interval."""
    v = [x for x in values if x is not None and np.isfinite(x)]
    return fmt_interval(float(np.mean(v)) if v else None, bootstrap_mean(v), digits)


def group(records: list[dict], split: str, method: str, perturbation) -> list[dict]:
    """The records of one (split or "all", method, perturbation or None for the first) group."""
    perts = list(dict.fromkeys(r.get("perturbation", "nominal") for r in records))
    pert = perturbation if perturbation is not None else (perts[0] if perts else None)
    return [r for r in records if r["method"] == method and (split in ("all", None) or r["split"] == split)
            and r.get("perturbation", "nominal") == pert]


def measure(records: list[dict], split: str, method: str, perturbation, metric: str):
    """(value, 95 % interval) of one summary column (``grlsnam.navigation.metrics.SUMMARY_METRICS``)
    over a group's episodes: Wilson for the success rate, the percentile bootstrap of the mean for
    every other column; (None, None) where the group has no value."""
    from grlsnam.navigation import metrics as registry

    pops = registry.populations(group(records, split, method, perturbation))
    m = next(x for x in registry.SUMMARY_METRICS if x.column == metric)
    raw = [r.get(m.field, m.default) for r in pops[m.population]]
    raw = [v for v in raw if v is not None]
    # a rate: success, the authors' success, and any column whose every value is 0 or 1 (collisions
    # under the strict rule, SPL where nothing succeeds): Wilson's interval, never a zero-width one
    if raw and all(isinstance(v, bool) or v in (0, 1) for v in raw):
        k = int(sum(bool(v) for v in raw))
        return m.scale * k / len(raw), tuple(m.scale * x for x in wilson(k, len(raw)))
    vals = [m.scale * v for v in raw if np.isfinite(v)]
    if not vals:
        return None, None
    return float(np.mean(vals)), bootstrap_mean(vals)
