"""Evaluation metrics, one documented definition each (docs/metrics.md). Same code for every method.

* success: the episode ended with termination ``success``.
* SPL (Anderson et al. 2018, as habitat-lab): S * l / max(l, p), l = length of the shortest
  *feasible* path of the ring at its minimum scale on the true map, any-angle
  (:func:`grlsnam.world.any_angle.reference_length`), p = executed length. ``spl_bound`` = straight
  line / l: the straight-line SPL of the shortest path a ring at s >= s_min fits through (the
  authors' SPL, whose path stops 0.30 m short of the goal, can exceed it by at most l / (l - 0.30)).
  ``spl_straight`` uses the straight start-goal line for l instead (as the authors' code does).
* detour: p / l, successful runs only.
* min / mean clearance: ring boundary to the true obstacles and walls along the run; collisions and
  contact events; path length (:func:`trajectory_metrics`, which the episode record takes).
* smoothness: mean |heading change| per metre, and OMPL's PathGeometric::smoothness.
* collisions: number of steps in penetration.
* mapping ratio: union of the sensing windows over the world, on a 0.05 m raster (episode).
* the authors' definitions, side by side with ours (``paper_*``, :func:`paper_metrics`): success
  within 0.30 m of the goal, SPL and detour against the straight line up to that point, minimum
  clearance of the robot *centre* to the obstacle surfaces, and mapping ratio as the fraction of a
  0.1 m lattice over the obstacles' extent plus 2 m that came within 1 m of the centre.
* sample efficiency (learned methods): normalised AUC of a curve against training steps, and the
  first step at which it reaches a threshold (80 % success, SPL >= 0.7).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


def heading_change_per_metre(traj: np.ndarray) -> float:
    """Mean absolute heading change per metre of path (segments shorter than 1 mm are skipped)."""
    traj = np.asarray(traj, dtype=np.float64).reshape(-1, 2)
    d = np.diff(traj, axis=0)
    seg = np.linalg.norm(d, axis=1)
    keep = seg > 1e-3
    if keep.sum() < 2:
        return 0.0
    ang = np.unwrap(np.arctan2(d[keep, 1], d[keep, 0]))
    return float(np.sum(np.abs(np.diff(ang))) / max(seg.sum(), 1e-9))


def trajectory_metrics(traj: np.ndarray, clearance_true, contact, termination: str, straight: float) -> dict:
    """An episode's own metrics from its trajectory (M, 2) and per-step true clearances: path
    length, min / mean clearance, collisions (steps in contact) and contact events (onsets),
    smoothness and SPL against the straight line. ``contact`` (per step, optional): steps in
    contact when the true clearance alone cannot tell (a ring wrapped round an obstacle has every
    sample outside it); by default a step is in contact when its true clearance is negative."""
    path = float(np.sum(np.linalg.norm(np.diff(traj, axis=0), axis=1))) if len(traj) > 1 else 0.0
    ct = np.asarray(clearance_true, dtype=np.float64)
    if ct.size == 0:
        ct = np.array([np.inf])
    success = termination == "success"
    inside = ct < 0
    if contact is not None and len(contact):
        inside = np.asarray(contact, dtype=np.float64) > 0.5
    collisions, min_clear = int(np.sum(inside)), float(ct.min())
    if collisions:
        min_clear = min(min_clear, 0.0)
    events = int(inside[0]) + int(np.sum(inside[1:] & ~inside[:-1])) if len(inside) else 0  # contact onsets
    if termination == "collision":
        # a ring that wrapped round an obstacle (its centre inside it) collided with every boundary
        # sample outside: the fields must say so too (at least one collision, clearance <= 0)
        collisions, min_clear, events = max(collisions, 1), min(min_clear, 0.0), max(events, 1)
    return {"path_length": path, "min_clearance": min_clear, "mean_clearance": float(ct.mean()),
            "collisions": collisions, "contact_events": events, "smoothness": heading_change_per_metre(traj),
            "spl_straight": float(success * straight / max(straight, path)) if path > 0 else 0.0}


def spl(success: bool, shortest: float | None, path_length: float) -> float:
    """S * l / max(l, p); 0 for failures or when no feasible reference exists."""
    if not success or shortest is None or not np.isfinite(shortest) or shortest <= 0:
        return 0.0
    return float(shortest / max(shortest, path_length))


def success_summary(records: list[dict], shortest: list) -> dict:
    """A learning curve's point over a set of episodes: success and collision rates, and the mean
    SPL (a failure counts 0) against each episode's shortest feasible length ``shortest[i]``."""
    return {"success_rate": float(np.mean([r["success"] for r in records])),
            "collision_rate": float(np.mean([r["termination"] == "collision" for r in records])),
            "mean_spl": float(np.mean([spl(r["success"], ref, r["path_length"]) for r, ref in zip(records, shortest)]))}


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


OMPL_SPACING = 0.1   # m: the arc-length spacing the reported OMPL smoothness resamples a path at
# the version of the metrics a record carries: part of each job's digest, so that --resume never
# mixes records measured by two definitions (2: OMPL smoothness on the resampled path; 3: the SPL
# reference is the any-angle shortest path, grlsnam.world.any_angle, and spl_bound is recorded)
METRICS_VERSION = 3


def resample_by_arc_length(points, spacing: float) -> np.ndarray:
    """The path through ``points`` (M, 2) resampled every ``spacing`` m of arc length, its two ends
    kept (the last interval may be shorter); repeated points are dropped first."""
    pts = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    if len(pts) < 2:
        return pts
    seg = np.linalg.norm(np.diff(pts, axis=0), axis=1)
    keep = np.concatenate([[True], seg > 0])
    pts, arc = pts[keep], np.concatenate([[0.0], np.cumsum(seg[seg > 0])])
    if arc[-1] <= 0:
        return pts[:1]
    s = np.append(np.arange(0.0, arc[-1], spacing), arc[-1])
    return np.stack([np.interp(s, arc, pts[:, 0]), np.interp(s, arc, pts[:, 1])], 1)


def path_ompl_smoothness(points, spacing: float = OMPL_SPACING) -> float:
    """:func:`ompl_smoothness` of the path resampled every ``spacing`` m (OMPL's sum grows with the
    number of vertices: on per-step vertices it measures how densely a method samples its path, so
    every method's path is resampled alike first)."""
    return ompl_smoothness(resample_by_arc_length(points, spacing))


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


def episode_metrics(ep: dict, shortest: float | None, straight: float | None = None) -> dict:
    """SPL, detour and OMPL smoothness of one episode record, given the reference length; with the
    straight start-goal distance also ``spl_bound``, straight / shortest: the straight-line SPL of
    the shortest path the ring fits through (a ring that keeps clear scores at most that, or
    l / (l - 0.30) times it by the authors' SPL, whose path stops 0.30 m short of the goal)."""
    return {
        "spl": spl(ep["success"], shortest, ep["path_length"]),
        "detour": detour(ep["success"], shortest, ep["path_length"]),
        "ompl_smoothness": path_ompl_smoothness(ep["trajectory"]),
        "reference_length": shortest,
        "spl_bound": None if (straight is None or not shortest) else float(min(1.0, straight / shortest)),
    }


# The authors' definitions (their evaluation code's conventions, written from those facts).
PAPER_REACH = 0.30     # m: success when the centre comes this close to the goal
PAPER_LATTICE = 0.1    # m: spacing of the mapping lattice
PAPER_SENSE = 1.0      # m: a lattice point is mapped when the centre came this close
PAPER_MARGIN = 2.0     # m: the mapping workspace is the obstacles' extent plus this on each side


def paper_workspace(scene) -> tuple[np.ndarray, np.ndarray]:
    """Lower and upper corners of the authors' metric workspace: the obstacles' extent (circles,
    occupied raster cells) plus PAPER_MARGIN on each side; the scene bounds when it has none."""
    lo, hi = [], []
    if len(scene.obstacles):
        c = np.asarray(scene.obstacles, dtype=np.float64)
        lo.append((c[:, :2] - c[:, 2:3]).min(axis=0))
        hi.append((c[:, :2] + c[:, 2:3]).max(axis=0))
    occ = scene.occupancy
    if occ is not None and occ.grid.any():
        iy, ix = np.nonzero(occ.grid)
        lo.append(occ.origin + np.array([ix.min(), iy.min()]) * occ.resolution)
        hi.append(occ.origin + np.array([ix.max() + 1, iy.max() + 1]) * occ.resolution)
    if not lo:
        return scene.bounds[:2].copy(), scene.bounds[2:].copy()
    return np.min(lo, axis=0) - PAPER_MARGIN, np.max(hi, axis=0) + PAPER_MARGIN


def paper_mapping_ratio(scene, trajectory) -> float:
    """Fraction of a PAPER_LATTICE lattice over :func:`paper_workspace` within PAPER_SENSE of a
    trajectory point (centre positions)."""
    from scipy.spatial import cKDTree

    traj = np.asarray(trajectory, dtype=np.float64).reshape(-1, 2)
    lo, hi = paper_workspace(scene)
    xs = np.arange(lo[0] + PAPER_LATTICE / 2, hi[0], PAPER_LATTICE)
    ys = np.arange(lo[1] + PAPER_LATTICE / 2, hi[1], PAPER_LATTICE)
    lattice = np.stack(np.meshgrid(xs, ys), -1).reshape(-1, 2)
    if len(traj) == 0 or len(lattice) == 0:
        return 0.0
    d, _ = cKDTree(traj).query(lattice, distance_upper_bound=PAPER_SENSE)
    return float(np.mean(d <= PAPER_SENSE))


def add_record_metrics(ep: dict, scene, shortest: float | None) -> dict:
    """``ep`` with the metrics every evaluated record carries (``eval.runner`` and ``grlsnam
    navigate`` alike): :func:`episode_metrics` against the shortest feasible path ``shortest``
    (``grlsnam.world.any_angle.reference_length``) and the authors' :func:`paper_metrics`."""
    ep.update(episode_metrics(ep, shortest, float(np.linalg.norm(scene.goal - scene.start))))
    ep.update(paper_metrics(ep, scene))
    return ep


def paper_metrics(ep: dict, scene) -> dict:
    """The authors' definitions for one episode record (``paper_`` fields). Their episode ends when
    the centre first comes within PAPER_REACH of the goal: path length, clearance and mapping are
    taken up to that point (the whole run when it never does)."""
    traj = np.asarray(ep["trajectory"], dtype=np.float64).reshape(-1, 2)
    near = np.nonzero(np.linalg.norm(traj - scene.goal, axis=1) <= PAPER_REACH)[0]
    success = bool(len(near))
    upto = traj[: near[0] + 1] if success else traj
    p = float(np.sum(np.linalg.norm(np.diff(upto, axis=0), axis=1))) if len(upto) > 1 else 0.0
    straight = float(np.linalg.norm(scene.goal - scene.start))
    has_obstacles = len(scene.obstacles) or (scene.occupancy is not None and scene.occupancy.grid.any())
    clearance = float(scene.signed_distance(upto)[0].min()) if has_obstacles and len(upto) else None
    return {
        "paper_success": success,
        "paper_spl": spl(success, straight, p) if p > 0 else 0.0,
        "paper_detour": detour(success, straight, p),
        "paper_min_clearance": clearance,
        "paper_mapping_ratio": paper_mapping_ratio(scene, upto),
    }


# ---------------------------------------------------------------------------------- the registry
@dataclass(frozen=True)
class Metric:
    """One column of summary.csv and the report: the mean of an episode record's ``field``
    (times ``scale``) over a population of a (split, method, perturbation) group's episodes:

    ``every``: all of them (errors included); ``all``: those that ran (no error); ``success``: the
    successful ones (the paper's Table 1 reports quality over these); ``paper_all`` / ``paper_success``:
    the records with the authors' definitions, all or successful under their 0.30 m rule.
    ``default``: the value of a record without the field (None: left out of the mean).
    The report's Table 1 (ours) and the authors' Table 1 show the metrics with a ``table1`` /
    ``paper_table1`` position (spaced by 10, so a new one fits between), headed ``label``, with
    ``digits`` decimals. ``better`` ("max" or "min") puts the metric in the report's "who wins
    where" list under ``wins``. ``doc``: a one-line description, for readers of this registry (the
    report does not print it; docs/metrics.md has the definitions)."""

    column: str
    field: str
    population: str
    scale: float = 1.0
    default: float | None = None
    doc: str = ""
    label: str = ""
    digits: int = 2
    table1: int | None = None
    paper_table1: int | None = None
    better: str = ""
    wins: str = ""

    def __post_init__(self):
        if self.population not in POPULATIONS:
            raise ValueError(f"metric {self.column}: population {self.population!r} not in {POPULATIONS}")
        if (self.table1 is not None or self.paper_table1 is not None) and not self.label:
            raise ValueError(f"metric {self.column}: a table column needs a label")
        if self.better not in ("", "max", "min") or bool(self.better) != bool(self.wins):
            raise ValueError(f"metric {self.column}: 'better' is 'max' or 'min' and goes with a 'wins' label")


POPULATIONS = ("every", "all", "success", "paper_all", "paper_success")

# summary.csv's columns after split, method, perturbation, episodes, successes, errors (docs/metrics.md)
SUMMARY_METRICS = (
    Metric("success_rate", "success", "all", doc="reached the goal (ours: centre within 0.05 m)",
           label="success", table1=60, better="max", wins="success rate"),
    Metric("spl_all", "spl", "all", default=0.0, doc="SPL over every episode (0 for a failure)",
           label="SPL (all episodes) ↑", table1=80),
    Metric("spl", "spl", "success", doc="SPL, l = shortest feasible path", label="SPL ↑", table1=0,
           better="max", wins="SPL (successful runs)"),
    Metric("detour", "detour", "success", doc="path length / shortest feasible path", label="detour ↓", table1=10),
    Metric("min_clearance", "min_clearance", "success", doc="ring boundary to the true map, m",
           label="min clearance (m) ↑", digits=3, table1=20, better="max", wins="minimum clearance"),
    Metric("mean_clearance", "mean_clearance", "success"),
    Metric("mapping_pct", "mapping_ratio", "success", scale=100.0, doc="% of the world's cells sensed",
           label="mapping ratio (%) ↓", digits=1, table1=30, better="min", wins="mapping ratio"),
    Metric("smoothness", "smoothness", "success", doc="mean |heading change| per metre",
           label="smoothness (rad/m) ↓", table1=40, better="min", wins="smoothness"),
    Metric("ompl_smoothness", "ompl_smoothness", "success", doc="OMPL's smoothness of the path resampled every 0.1 m"),
    Metric("collisions", "collisions", "all", doc="steps in contact per episode"),
    Metric("contact_events", "contact_events", "all", doc="contact onsets per episode"),
    Metric("sensed_penetrations", "sensed_penetrations", "all",
           doc="steps per episode that entered the sensed map (ring methods; 0 by construction)"),
    Metric("true_contacts_unsensed", "true_contacts_unsensed", "all",
           doc="steps per episode in true-map contact while clear of the sensed map (ring methods)"),
    Metric("spl_straight", "spl_straight", "success", doc="SPL against the straight line",
           label="SPL (straight)", table1=50),
    Metric("steps", "steps", "success"),
    Metric("wall_s", "wall_s", "every"),
    # the authors' definitions beside ours (docs/metrics.md, "Both sets of definitions")
    Metric("spl_bound", "spl_bound", "all",
           doc="straight line / shortest feasible path: the straight-line SPL of the shortest path the ring fits through",
           label="SPL bound", paper_table1=5),
    Metric("paper_success_rate", "paper_success", "paper_all", doc="centre within 0.30 m",
           label="success (0.30 m)", paper_table1=40),
    Metric("paper_spl", "paper_spl", "paper_success", doc="SPL against the straight line up to 0.30 m",
           label="SPL ↑", paper_table1=0),
    Metric("paper_detour", "paper_detour", "paper_success", label="detour ↓", paper_table1=10),
    Metric("paper_min_clearance", "paper_min_clearance", "paper_success", doc="centre to obstacle surface, m",
           label="min clearance, centre (m) ↑", digits=3, paper_table1=20),
    Metric("paper_mapping_pct", "paper_mapping_ratio", "paper_success", scale=100.0,
           doc="% of a 0.1 m lattice over the obstacles' extent + 2 m within 1 m of the centre",
           label="mapping ratio (%) ↓", digits=1, paper_table1=30),
)


def table_metrics(table: str) -> list:
    """The registry's columns of a report table (``"table1"`` or ``"paper_table1"``), in order."""
    cols = [m for m in SUMMARY_METRICS if getattr(m, table) is not None]
    return sorted(cols, key=lambda m: getattr(m, table))


def mean_finite(vals):
    vals = [v for v in vals if v is not None and np.isfinite(v)]
    return float(np.mean(vals)) if vals else None


def populations(records: list[dict]) -> dict:
    """The populations of a group of episode records (see :class:`Metric`)."""
    ok = [r for r in records if r.get("error") is None]
    have = [r for r in ok if "paper_success" in r]
    return {"every": records, "all": ok, "success": [r for r in ok if r["success"]],
            "paper_all": have, "paper_success": [r for r in have if r["paper_success"]]}


def summarize_group(records: list[dict]) -> dict:
    """Every SUMMARY_METRICS column of one group of episode records."""
    pops = populations(records)
    out = {}
    for m in SUMMARY_METRICS:
        vals = [r.get(m.field, m.default) for r in pops[m.population]]
        out[m.column] = mean_finite([None if v is None else m.scale * v for v in vals])
    return out
