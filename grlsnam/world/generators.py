"""Procedural scene generators: ``gates``, ``clutter``, ``sine-corridor``, ``paper`` (the
authors' world distribution: their case 1; ``paper-case2`` their case 2; ``paper-e1`` case 2 with
their e1.py start and goal) and ``paper-approx`` (our first approximation of it, kept for the
shipped meta-policies).

Every generator is deterministic in its seed and returns only scenes that are
* solvable for the ring at its minimum scale: a grid path with clearance >= r_min exists on
  the true map (:func:`grlsnam.world.grid_path.feasible_path`), and
* not trivially solvable: the straight segment start-goal is blocked for a disc of the rest
  radius (:func:`grlsnam.world.grid_path.segment_clear`), and
* startable: the ring at its start scale (1 unless the generator starts it squeezed) clears every
  obstacle and bound at the start by START_MARGIN.
A draw that fails any check is redrawn from the same seeded generator (bounded tries).
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from functools import partial

import numpy as np
from scipy.stats import qmc

from ..errors import GrlsnamInputError
from .grid_path import feasible_path, segment_clear
from ..robot import RingParams
from .scene import Scene

MAX_TRIES = 60
CHECK_RESOLUTION = 0.05
START_MARGIN = 0.02  # m of clearance of the ring at rest at its start (also for jittered starts)


@dataclass(frozen=True)
class GatesConfig:
    """A corridor crossed by walls of circles, each with one gate (opening)."""

    length: float = 9.5
    width: float = 3.6
    n_gates: tuple = (2, 4)
    wall_radius: float = 0.22
    narrow_gap: tuple = (0.45, 0.62)   # between 2 r_min (0.35) and 2 r_rest (0.70)
    wide_gap: tuple = (0.85, 1.2)
    p_narrow: float = 0.5              # at least one gate is always narrow


@dataclass(frozen=True)
class ClutterConfig:
    """Poisson-disc circular obstacles in a strip."""

    length: float = 9.5
    width: float = 3.6
    n_obstacles: tuple = (12, 22)
    radius: tuple = (0.25, 0.8)
    spacing: float = 1.1               # Poisson-disc radius between centres


@dataclass(frozen=True)
class SineCorridorConfig:
    """A winding corridor with walls of circles and clusters of clutter inside."""

    length: float = 10.0
    width: float = 6.0
    amplitude: tuple = (0.8, 1.6)
    wavelength: tuple = (4.0, 7.0)
    half_width: tuple = (0.55, 0.75)
    wall_radius: float = 0.2
    n_clusters: tuple = (1, 3)
    cluster_size: tuple = (1, 3)
    clutter_radius: tuple = (0.08, 0.16)


def _wall_column(x: float, y0: float, y1: float, r: float) -> list:
    """Circles of radius r with centres from y0 to y1 (inclusive), spaced 1.2 r."""
    if y1 < y0:
        return []
    n = max(1, int(np.ceil((y1 - y0) / (1.2 * r))) + 1)
    return [[x, y, r] for y in np.linspace(y0, y1, n)]


def _draw_gates(rng: np.random.Generator, cfg: GatesConfig, robot: RingParams):
    n = int(rng.integers(cfg.n_gates[0], cfg.n_gates[1] + 1))
    xs = np.linspace(1.8, cfg.length - 1.8, n) + rng.uniform(-0.3, 0.3, n)
    narrow = rng.uniform(size=n) < cfg.p_narrow
    narrow[rng.integers(n)] = True
    r = cfg.wall_radius
    circles, gates = [], []
    for x, is_narrow in zip(xs, narrow):
        gap = rng.uniform(*(cfg.narrow_gap if is_narrow else cfg.wide_gap))
        yc = rng.uniform(0.8 + gap / 2, cfg.width - 0.8 - gap / 2)
        lo, hi = yc - gap / 2 - r, yc + gap / 2 + r    # centres of the two gate-post circles
        circles += _wall_column(x, -0.1, lo, r)
        circles += _wall_column(x, hi, cfg.width + 0.1, r)
        gates.append({"x": float(x), "y": float(yc), "gap": float(gap)})
    start = np.array([0.6, rng.uniform(0.8, cfg.width - 0.8)])
    goal = np.array([cfg.length - 0.6, rng.uniform(0.8, cfg.width - 0.8)])
    return np.array([0, 0, cfg.length, cfg.width]), start, goal, np.array(circles), {"gates": gates}


def _clear_of(circles: np.ndarray, p: np.ndarray, margin: float) -> np.ndarray:
    return np.linalg.norm(circles[:, :2] - p, axis=1) - circles[:, 2] >= margin


def _draw_clutter(rng: np.random.Generator, cfg: ClutterConfig, robot: RingParams):
    start = np.array([0.6, rng.uniform(0.8, cfg.width - 0.8)])
    goal = np.array([cfg.length - 0.6, rng.uniform(0.8, cfg.width - 0.8)])
    engine = qmc.PoissonDisk(d=2, radius=cfg.spacing, rng=rng, l_bounds=[1.2, -0.2],
                             u_bounds=[cfg.length - 1.2, cfg.width + 0.2])
    centres = engine.fill_space()
    rng.shuffle(centres)
    n = int(rng.integers(cfg.n_obstacles[0], cfg.n_obstacles[1] + 1))
    centres = centres[:n]
    radii = rng.uniform(*cfg.radius, len(centres))
    circles = np.column_stack([centres, radii])
    keep = _clear_of(circles, start, robot.rest_radius + 0.1) & _clear_of(circles, goal, robot.rest_radius + 0.1)
    return np.array([0, 0, cfg.length, cfg.width]), start, goal, circles[keep], {}


def _draw_sine_corridor(rng: np.random.Generator, cfg: SineCorridorConfig, robot: RingParams):
    amp = rng.uniform(*cfg.amplitude)
    lam = rng.uniform(*cfg.wavelength)
    phase = rng.uniform(0, 2 * np.pi)
    hw = rng.uniform(*cfg.half_width)
    y0 = cfg.width / 2
    x = np.linspace(0.0, cfg.length, 600)
    y = y0 + amp * np.sin(2 * np.pi * x / lam + phase)
    dy = np.gradient(y, x)
    nrm = np.stack([-dy, np.ones_like(dy)], 1) / np.sqrt(1 + dy**2)[:, None]
    mid = np.stack([x, y], 1)
    r = cfg.wall_radius
    circles = []
    for side in (-1.0, 1.0):
        wall = mid + side * (hw + r) * nrm[:, :]
        keep = [0]
        for i in range(1, len(wall)):
            if np.linalg.norm(wall[i] - wall[keep[-1]]) >= 1.2 * r:
                keep.append(i)
        circles += [[px, py, r] for px, py in wall[keep]]
    # clusters of small clutter inside the corridor, off the centre line
    for _ in range(int(rng.integers(cfg.n_clusters[0], cfg.n_clusters[1] + 1))):
        i = int(rng.integers(len(x) // 5, 4 * len(x) // 5))
        side = rng.choice([-1.0, 1.0])
        for _ in range(int(rng.integers(cfg.cluster_size[0], cfg.cluster_size[1] + 1))):
            rc = rng.uniform(*cfg.clutter_radius)
            off = side * rng.uniform(0.35, 0.8) * hw
            c = mid[i] + off * nrm[i] + rng.normal(0, 0.08, 2)
            circles.append([c[0], c[1], rc])
    circles = np.array(circles)
    start = mid[int(0.04 * len(x))].copy()
    goal = mid[int(0.96 * len(x))].copy()
    keep = _clear_of(circles, start, robot.rest_radius * 0.6) & _clear_of(circles, goal, robot.rest_radius * 0.6)
    circles = circles[keep]
    circles = circles[(circles[:, 1] > -0.5) & (circles[:, 1] < cfg.width + 0.5)]
    return np.array([0, 0, cfg.length, cfg.width]), start, goal, circles, {"amplitude": amp, "wavelength": lam}


@dataclass(frozen=True)
class PaperApproxConfig:
    """The first approximation of the authors' world (kept as ``paper-approx``: the shipped
    meta-policies were trained on it; ``paper`` is the authors' distribution): circles of radius U(0.25, 0.80)
    placed in x in [-0.5, 9], y in [-1.8, 1.8]; 12-22 obstacles, of which 3-5 gates (two circles
    each, a gap of 0.50-0.59 m between their surfaces, across a wiggly corridor from the start to
    the goal) and 2-4 intruders into that corridor; the rest is clutter outside the corridor. Start
    (9, 0.2), goal (-1, -0.5). No walls: the bounds are the obstacles' extent plus 2 m on each side."""

    n_obstacles: tuple = (12, 22)
    n_gates: tuple = (3, 5)
    gap: tuple = (0.50, 0.59)
    n_intruders: tuple = (2, 4)
    radius: tuple = (0.25, 0.80)
    x_range: tuple = (-0.5, 9.0)
    y_range: tuple = (-1.8, 1.8)
    start: tuple = (9.0, 0.2)
    goal: tuple = (-1.0, -0.5)
    amplitude: tuple = (0.2, 0.6)      # m, lateral wiggle of the corridor line
    wavelength: tuple = (4.0, 8.0)     # m
    corridor_half_width: float = 0.6   # clutter surfaces stay this far from the corridor line
    intrusion: tuple = (-0.15, 0.25)   # m, intruder surface to the corridor line (< 0: it covers the line)
    margin: float = 2.0                # m of free space around the obstacles' extent


def _approx_corridor(rng: np.random.Generator, cfg: PaperApproxConfig, n: int = 400):
    """The wiggly corridor line from start to goal: points (n, 2) and unit normals (n, 2)."""
    a, b = np.asarray(cfg.start, float), np.asarray(cfg.goal, float)
    t = np.linspace(0.0, 1.0, n)
    amp, lam, phase = rng.uniform(*cfg.amplitude), rng.uniform(*cfg.wavelength), rng.uniform(0, 2 * np.pi)
    length = float(np.linalg.norm(b - a))
    u = (b - a) / length
    nrm0 = np.array([-u[1], u[0]])
    pts = a + t[:, None] * (b - a) + (amp * np.sin(np.pi * t) * np.sin(2 * np.pi * t * length / lam + phase))[:, None] * nrm0
    tan = np.gradient(pts, axis=0)
    tan /= np.linalg.norm(tan, axis=1, keepdims=True)
    return pts, np.stack([-tan[:, 1], tan[:, 0]], 1)


def _draw_paper_approx(rng: np.random.Generator, cfg: PaperApproxConfig, robot: RingParams):
    line, nrm = _approx_corridor(rng, cfg)
    n = len(line)
    n_gates = int(rng.integers(cfg.n_gates[0], cfg.n_gates[1] + 1))
    n_intr = int(rng.integers(cfg.n_intruders[0], cfg.n_intruders[1] + 1))
    n_total = int(rng.integers(max(cfg.n_obstacles[0], 2 * n_gates + n_intr), max(cfg.n_obstacles[1], 2 * n_gates + n_intr) + 1))
    circles, gates = [], []
    at = np.linspace(0.12, 0.88, n_gates) + rng.uniform(-0.03, 0.03, n_gates)
    for tg in at:
        i = int(tg * (n - 1))
        gap = rng.uniform(*cfg.gap)
        for side in (-1.0, 1.0):
            r = rng.uniform(*cfg.radius)
            circles.append([*(line[i] + side * (gap / 2 + r) * nrm[i]), r])
        gates.append({"x": float(line[i, 0]), "y": float(line[i, 1]), "gap": float(gap)})
    free_t = [t for t in np.linspace(0.08, 0.92, 200) if np.min(np.abs(at - t)) > 0.06]
    for tg in rng.choice(free_t, size=n_intr, replace=False):
        i = int(tg * (n - 1))
        r = rng.uniform(*cfg.radius)
        side = rng.choice([-1.0, 1.0])
        circles.append([*(line[i] + side * (r + rng.uniform(*cfg.intrusion)) * nrm[i]), r])
    ends = np.array([cfg.start, cfg.goal], float)
    for _ in range(400):
        if len(circles) >= n_total:
            break
        r = rng.uniform(*cfg.radius)
        c = np.array([rng.uniform(*cfg.x_range), rng.uniform(*cfg.y_range)])
        if np.min(np.linalg.norm(line - c, axis=1)) < r + cfg.corridor_half_width:
            continue
        if np.min(np.linalg.norm(ends - c, axis=1)) < r + robot.rest_radius + 0.3:
            continue
        cs = np.array(circles)
        if np.min(np.linalg.norm(cs[:, :2] - c, axis=1) - cs[:, 2]) < r + 0.1:
            continue
        circles.append([c[0], c[1], r])
    circles = np.array(circles)
    lo = (circles[:, :2] - circles[:, 2:3]).min(axis=0) - cfg.margin  # the authors' metric workspace
    hi = (circles[:, :2] + circles[:, 2:3]).max(axis=0) + cfg.margin
    return (np.concatenate([lo, hi]), ends[0].copy(), ends[1].copy(), circles,
            {"gates": gates, "n_intruders": n_intr, "no_walls": True})


@dataclass(frozen=True)
class PaperConfig:
    """The authors' world distribution: the facts of their generator (CVC-Lab/GRL-SNAM,
    ``scripts/ring_dataset_maxmin.py``: ``sample_obstacles_case1_tight`` for ``case`` 1,
    ``sample_obstacles_case2_harder`` for ``case`` 2) in our code. A corridor line wiggles across
    the straight line from the start (9, 0.2) to the goal (-1, -0.5) (after their swap):
    amplitude 0.35 m over 0.6 of a period in case 1; three segments of amplitude 0.9-1.5x and
    frequency 0.9-1.6x those, each restarting its phase, in case 2. Its half-width is half the gap
    plus 1 cm, the gap (between gate surfaces) U(0.70, 0.80) x 2 r + U(0.01, 0.03) in case 1,
    U(0.65, 0.90) x 2 r + U(0.01, 0.04) in case 2 (r = 0.35 m, their ring). Gates: a circle on each
    side of the corridor at t in U(0.18, 0.82), radii U(0.32, 0.55) (case 2: 4-6 gates at t in
    U(0.10, 0.90), radii U(0.34, 0.60), shifted together along the start-goal line by up to 0.18 of
    its length). Intruders: U(0.65, 0.90) (case 2: U(0.80, 0.98)) of the half gap deep, capped so
    their surface stays outside the gap (so in practice they sit beside the corridor; in case 2 the
    cap leaves none). Case 2 adds 2-3 clusters of 3-6 circles just outside the corridor and 1-2
    belts of 4-6 circles along it (pockets). Clutter: circles of radius U(0.25, 0.80) in
    x in [-0.5, 9], y in [-1.8, 1.8] outside the corridor, up to 12-22 in all (case 2: 16-29).
    Every circle keeps 0.08 m from every other and r + 0.9 m from the start and the goal.

    ``placement`` "e1" draws the start and goal as their ``experiments/e1.py`` does (the paper's
    Table 1 protocol): start x in [0, 8], y in [-3, -2], goal x in [0, 8], y in [2, 3], across the
    corridor; a point is kept when our ring fits there at its minimum scale (clearance >= r_min +
    START_MARGIN; theirs asks for their r_min), and the ring starts as large as it fits
    (``Scene.start_scale``). No walls: the bounds are the extent of the obstacles, the start and
    the goal plus ``margin`` on each side."""

    case: int = 1
    placement: str = "default"         # "default" (their generator's start/goal) or "e1"
    start: tuple = (9.0, 0.2)
    goal: tuple = (-1.0, -0.5)
    robot_radius: float = 0.35         # their ring's radius at s = 1 (sets the gap)
    x_range: tuple = (-0.5, 9.0)
    y_range: tuple = (-1.8, 1.8)
    radius: tuple = (0.25, 0.80)
    n_obstacles: tuple = (12, 22)
    n_gates: tuple = (3, 5)
    n_intruders: tuple = (2, 4)
    wiggle_amp: float = 0.35
    wiggle_k: float = 0.6
    separation: float = 0.08           # min_separation_slack
    end_clearance: float = 0.9         # min_start_clear, min_goal_clear
    tries: int = 6000                  # poisson_max_tries
    e1_start: tuple = (0.0, 8.0, -3.0, -2.0)   # x0, x1, y0, y1
    e1_goal: tuple = (0.0, 8.0, 2.0, 3.0)
    margin: float = 2.0                # m of free space round the obstacles, start and goal


class _PaperWorld:
    """One draw of the authors' corridor and the circles placed so far (their placement rules)."""

    EPS = 0.012

    def __init__(self, rng: np.random.Generator, cfg: PaperConfig):
        self.rng, self.cfg = rng, cfg
        self.p0, self.p1 = np.asarray(cfg.start, float), np.asarray(cfg.goal, float)
        self.length = float(np.linalg.norm(self.p1 - self.p0))
        self.d01 = (self.p1 - self.p0) / self.length
        self.ortho = np.array([-self.d01[1], self.d01[0]])
        if cfg.case == 1:
            self.amps, self.freqs, self.breaks = np.array([cfg.wiggle_amp]), np.array([cfg.wiggle_k]), None
            gap = rng.uniform(0.70, 0.80) * 2 * cfg.robot_radius + rng.uniform(0.01, 0.03)
            ts = np.linspace(0.0, 1.0, 80)
        else:
            self.breaks = np.array([0.0, 0.33, 0.66, 1.0])
            self.amps = rng.uniform(0.9 * cfg.wiggle_amp, 1.5 * cfg.wiggle_amp, 3)
            self.freqs = rng.uniform(0.9 * cfg.wiggle_k, 1.6 * cfg.wiggle_k, 3)
            gap = rng.uniform(0.65, 0.90) * 2 * cfg.robot_radius + rng.uniform(0.01, 0.04)
            ts = np.linspace(0.0, 1.0, 120)
        self.half_gap = 0.5 * max(gap, 0.11)          # their tube floor, 2 inflate + 0.01
        self.half_width = self.half_gap + 0.01
        self.line = np.stack([self.point(t) for t in ts])
        self.circles = np.zeros((0, 3))
        self.gates = []

    def point(self, t: float) -> np.ndarray:
        """The corridor line at t in [0, 1] (their ``centerline_point``, its t = 0 quirk included)."""
        base = (1 - t) * self.p0 + t * self.p1
        if self.breaks is None:
            w = self.amps[0] * np.sin(2 * np.pi * self.freqs[0] * t)
        else:
            seg = min(2, int(np.searchsorted(self.breaks, t) - 1))
            span = self.breaks[seg + 1] - self.breaks[seg]
            w = self.amps[seg] * np.sin(2 * np.pi * self.freqs[seg] * (t - self.breaks[seg]) / (span + 1e-12))
        return base + w * self.ortho

    def add(self, c, r, corridor: bool = True) -> bool:
        """Place a circle if it keeps its separation from the others and its clearance from the ends
        (and, with ``corridor``, stays outside the corridor)."""
        cfg = self.cfg
        c = np.asarray(c, float)
        if len(self.circles) and np.any(np.linalg.norm(self.circles[:, :2] - c, axis=1) < self.circles[:, 2] + r + cfg.separation):
            return False
        if min(np.linalg.norm(c - self.p0), np.linalg.norm(c - self.p1)) < r + cfg.end_clearance:
            return False
        if corridor and np.min(np.linalg.norm(self.line - c, axis=1)) < self.half_width + r:
            return False
        self.circles = np.vstack([self.circles, [c[0], c[1], r]])
        return True


def _paper_gates(w: _PaperWorld):
    rng, case2 = w.rng, w.cfg.case == 2
    lo, hi = w.cfg.n_gates
    n = int(rng.integers(max(4, lo + 1), hi + 2)) if case2 else int(rng.integers(lo, hi + 1))
    for _ in range(n):
        t = float(rng.uniform(0.10, 0.90) if case2 else rng.uniform(0.18, 0.82))
        g = w.point(t)
        r_l, r_r = (float(v) for v in rng.uniform(*((0.34, 0.60) if case2 else (0.32, 0.55)), 2))
        shift = (rng.uniform(-0.18, 0.18) * w.length if case2 else rng.uniform(-0.12, 0.12)) * w.d01
        c_l = g - w.ortho * (w.half_gap + r_l + w.EPS) + shift
        c_r = g + w.ortho * (w.half_gap + r_r + w.EPS) + shift
        n0 = len(w.circles)
        if w.add(c_l, r_l, corridor=False) and w.add(c_r, r_r, corridor=False):
            at = g + shift   # each surface is half the gap from here; the gap: their target plus 2 EPS
            w.gates.append({"x": float(at[0]), "y": float(at[1]), "gap": float(2 * w.half_gap + 2 * w.EPS)})
        else:
            w.circles = w.circles[:n0]     # a gate is placed whole or not at all


def _paper_intruders(w: _PaperWorld):
    rng, case2 = w.rng, w.cfg.case == 2
    lo, hi = w.cfg.n_intruders
    n = int(rng.integers(lo + 1, hi + 2)) if case2 else int(rng.integers(lo, hi + 1))
    for _ in range(n):
        t = float(rng.uniform(0.12, 0.88) if case2 else rng.uniform(0.20, 0.80))
        g = w.point(t)
        side = 1.0 if rng.uniform() < 0.5 else -1.0
        r = float(rng.uniform(0.32, 0.52) if case2 else rng.uniform(0.28, 0.48))
        depth = float(rng.uniform(0.80, 0.98) if case2 else rng.uniform(0.65, 0.90)) * w.half_gap
        depth = min(depth, w.half_gap - r - 2 * w.EPS)
        if case2 and depth < 0.02:
            continue
        c = g + side * w.ortho * (w.half_gap - depth + r + w.EPS)
        c = c + (rng.uniform(-0.18, 0.18) * w.length if case2 else rng.uniform(-0.10, 0.10)) * w.d01
        w.add(c, r, corridor=False)


def _paper_pockets(w: _PaperWorld):
    """Case 2's clusters just outside the corridor and its belts along it."""
    rng, cfg = w.rng, w.cfg
    for _ in range(int(rng.integers(2, 4))):
        base = w.point(float(rng.uniform(0.15, 0.85)))
        side = 1.0 if rng.uniform() < 0.5 else -1.0
        centre = base + side * w.ortho * (w.half_width + rng.uniform(0.12, 0.40))
        for _k in range(int(rng.integers(3, 7))):
            ang, rad = rng.uniform(0, 2 * np.pi), rng.uniform(0.0, 0.40)
            r = float(rng.uniform(cfg.radius[0], min(cfg.radius[1], 0.65)))
            w.add(centre + rad * np.array([np.cos(ang), np.sin(ang)]), r)
    for _ in range(int(rng.integers(1, 3))):
        base = w.point(float(rng.uniform(0.20, 0.80)))
        side = 1.0 if rng.uniform() < 0.5 else -1.0
        direction = w.d01 * rng.choice([1.0, -1.0])
        first = base + side * w.ortho * (w.half_width + rng.uniform(0.25, 0.60))
        n_links, step, r_link = int(rng.integers(4, 7)), rng.uniform(0.45, 0.75), rng.uniform(0.30, 0.55)
        for k in range(n_links):
            w.add(first + k * step * direction, float(r_link * rng.uniform(0.85, 1.15)))


def _paper_clutter(w: _PaperWorld):
    rng, cfg = w.rng, w.cfg
    lo, hi = cfg.n_obstacles
    target = int(rng.integers(max(16, lo + 4), hi + 8)) if cfg.case == 2 else int(rng.integers(max(10, lo), hi + 1))
    for _ in range(cfg.tries):
        if len(w.circles) >= target:
            break
        c = np.array([rng.uniform(*cfg.x_range), rng.uniform(*cfg.y_range)])
        w.add(c, float(rng.uniform(*cfg.radius)))


def _e1_point(rng: np.random.Generator, box, circles: np.ndarray, need: float, tries: int = 1000):
    """e1.py's ``sample_valid_point``: a uniform point of the box clearing every circle by ``need``
    (the last draw if none does, as theirs; the generator's start check then redraws the scene)."""
    for _ in range(tries):
        p = np.array([rng.uniform(box[0], box[1]), rng.uniform(box[2], box[3])])
        if not len(circles) or np.all(np.linalg.norm(circles[:, :2] - p, axis=1) - circles[:, 2] >= need):
            return p
    return p


def _draw_paper(rng: np.random.Generator, cfg: PaperConfig, robot: RingParams):
    if cfg.case not in (1, 2):
        raise GrlsnamInputError("paper.case", cfg.case, "must be 1 or 2")
    if cfg.placement not in ("default", "e1"):
        raise GrlsnamInputError("paper.placement", cfg.placement, "must be 'default' or 'e1'")
    w = _PaperWorld(rng, cfg)
    _paper_gates(w)
    _paper_intruders(w)
    if cfg.case == 2:
        _paper_pockets(w)
    _paper_clutter(w)
    circles = w.circles
    if cfg.placement == "e1":
        need = robot.r_min + START_MARGIN
        start = _e1_point(rng, cfg.e1_start, circles, need)
        goal = _e1_point(rng, cfg.e1_goal, circles, need)
    else:
        start, goal = w.p0.copy(), w.p1.copy()
    pts = np.vstack([circles[:, :2] - circles[:, 2:3], circles[:, :2] + circles[:, 2:3], [start], [goal]])
    bounds = np.concatenate([pts.min(axis=0) - cfg.margin, pts.max(axis=0) + cfg.margin])
    meta = {"gates": w.gates, "case": cfg.case, "placement": cfg.placement, "no_walls": True,
            "corridor": w.line, "corridor_half_width": w.half_width}
    if cfg.placement == "e1":
        c = float(np.min(np.linalg.norm(circles[:, :2] - start, axis=1) - circles[:, 2])) if len(circles) else np.inf
        # a hair under the largest fitting scale, so that rounding never fails the start check below
        meta["start_scale"] = float(np.clip((c - START_MARGIN) / robot.rest_radius - 1e-9, robot.s_min, 1.0))
    return bounds, start, goal, circles, meta


GENERATORS = {
    "gates": (_draw_gates, GatesConfig),
    "clutter": (_draw_clutter, ClutterConfig),
    "sine-corridor": (_draw_sine_corridor, SineCorridorConfig),
    "paper": (_draw_paper, PaperConfig),
    "paper-case2": (_draw_paper, partial(PaperConfig, case=2)),
    "paper-e1": (_draw_paper, partial(PaperConfig, case=2, placement="e1")),
    "paper-approx": (_draw_paper_approx, PaperApproxConfig),
}
# a generator's random stream is salted by its name; paper-approx keeps the salt it had when it was
# called "paper", so its scenes (and the shipped meta-policies' training data) stay what they were
SALT = {"paper-approx": "paper"}


def generate(name: str, seed: int, config=None, robot: RingParams | None = None, check: bool = True) -> Scene:
    """A solvable, non-trivial scene from generator ``name`` and ``seed`` (deterministic)."""
    if name not in GENERATORS:
        raise GrlsnamInputError("generator", name, f"unknown generator; choose from {sorted(GENERATORS)}")
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise GrlsnamInputError("seed", seed, "must be a non-negative integer")
    draw, cfg_type = GENERATORS[name]
    cfg = config or cfg_type()
    robot = robot or RingParams()
    rng = np.random.default_rng([int(seed), sum(map(ord, SALT.get(name, name)))])
    r_min = robot.r_min
    for attempt in range(MAX_TRIES):
        bounds, start, goal, circles, meta = draw(rng, cfg, robot)
        start_scale = meta.pop("start_scale", 1.0)
        try:
            scene = Scene(f"{name}-{seed}", bounds, start, goal, circles, None, robot,
                          meta={"generator": name, "seed": int(seed), "attempt": attempt, **meta},
                          start_scale=start_scale)
        except GrlsnamInputError:
            continue
        if not check:
            return scene
        if not segment_clear(scene, start, start, scene.start_radius + START_MARGIN):
            continue
        path = feasible_path(scene, r_min, CHECK_RESOLUTION)
        if path is None:
            continue
        if segment_clear(scene, start, goal, robot.rest_radius):
            continue
        scene.meta["feasible_length"] = path.length
        return scene
    raise RuntimeError(f"generator {name!r} found no solvable non-trivial scene for seed {seed} in {MAX_TRIES} draws")


def with_overrides(config, **kw):
    return replace(config, **kw)
