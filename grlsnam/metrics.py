"""Evaluation metrics, one documented definition each (docs/metrics.md). Same code for every method.

* success: the episode ended with termination ``success``.
* SPL (Anderson et al. 2018, as habitat-lab): S * l / max(l, p), l = shortest *feasible* path
  length for the ring on the true map (deformable A* without penalty), p = executed length.
  ``spl_straight`` uses the straight start-goal line for l instead (as the authors' code does).
* detour: p / l, successful runs only.
* min / mean clearance: ring boundary to the true obstacles and walls along the run (episode).
* smoothness: mean |heading change| per metre, and OMPL's PathGeometric::smoothness.
* collisions: number of steps in penetration.
* mapping ratio: union of the sensing windows over the world, on a 0.05 m raster (episode).
* sample efficiency (learned methods): normalised AUC of a curve against training steps, and the
  first step at which it reaches a threshold (80 % success, SPL >= 0.7).
"""

from __future__ import annotations

import math

import numpy as np


def spl(success: bool, shortest: float | None, path_length: float) -> float:
    """S * l / max(l, p); 0 for failures or when no feasible reference exists."""
    if not success or shortest is None or not np.isfinite(shortest) or shortest <= 0:
        return 0.0
    return float(shortest / max(shortest, path_length))


def detour(success: bool, shortest: float | None, path_length: float) -> float | None:
    """p / l for successful runs (None otherwise)."""
    if not success or shortest is None or shortest <= 0:
        return None
    return float(path_length / shortest)


def ompl_smoothness(points) -> float:
    """OMPL's smoothness: sum over interior vertices of (2 (pi - angle) / (a + b))^2, where a, b
    are the adjacent segment lengths and angle the vertex angle; 0 for a straight line.
    Vertices closer than 1 mm to their predecessor are dropped first."""
    pts = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    if len(pts) < 3:
        return 0.0
    keep = [0]
    for i in range(1, len(pts)):
        if np.linalg.norm(pts[i] - pts[keep[-1]]) > 1e-3:
            keep.append(i)
    pts = pts[keep]
    s = 0.0
    for i in range(1, len(pts) - 1):
        a = np.linalg.norm(pts[i] - pts[i - 1])
        b = np.linalg.norm(pts[i + 1] - pts[i])
        c = np.linalg.norm(pts[i + 1] - pts[i - 1])
        cos = np.clip((a * a + b * b - c * c) / (2 * a * b), -1.0, 1.0)
        k = 2.0 * (math.pi - math.acos(cos)) / (a + b)
        s += k * k
    return float(s)


def normalised_auc(steps, values) -> float:
    """Area under values(steps) (trapezoid) over the step span, values in [0, 1] -> AUC in [0, 1]."""
    x = np.asarray(steps, dtype=np.float64)
    y = np.asarray(values, dtype=np.float64)
    if len(x) < 2 or x[-1] <= x[0]:
        return float(y[0]) if len(y) else 0.0
    return float(np.trapezoid(y, x) / (x[-1] - x[0]))


def steps_to_threshold(steps, values, threshold: float):
    """First training step at which the curve reaches ``threshold`` (None if never)."""
    for s, v in zip(steps, values):
        if v >= threshold:
            return s
    return None


def episode_metrics(ep: dict, shortest: float | None) -> dict:
    """SPL, detour and OMPL smoothness of one episode record, given the reference length."""
    return {
        "spl": spl(ep["success"], shortest, ep["path_length"]),
        "detour": detour(ep["success"], shortest, ep["path_length"]),
        "ompl_smoothness": ompl_smoothness(ep["trajectory"]),
        "reference_length": shortest,
    }
