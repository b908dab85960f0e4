"""Procedural scene generators: ``gates``, ``clutter``, ``sine-corridor`` and ``paper`` (the
authors' world distribution).

Every generator is deterministic in its seed and returns only scenes that are
* solvable for the ring at its minimum scale: a grid path with clearance >= r_min exists on
  the true map (:func:`grlsnam.world.grid_path.feasible_path`), and
* not trivially solvable: the straight segment start-goal is blocked for a disc of the rest
  radius (:func:`grlsnam.world.grid_path.segment_clear`), and
* startable: the ring at rest clears every obstacle and bound at the start by START_MARGIN.
A draw that fails any check is redrawn from the same seeded generator (bounded tries).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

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
class PaperConfig:
    """The authors' world (the facts of their generator; our code): circles of radius U(0.25, 0.80)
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


def _corridor(rng: np.random.Generator, cfg: PaperConfig, n: int = 400):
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


def _draw_paper(rng: np.random.Generator, cfg: PaperConfig, robot: RingParams):
    line, nrm = _corridor(rng, cfg)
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


GENERATORS = {
    "gates": (_draw_gates, GatesConfig),
    "clutter": (_draw_clutter, ClutterConfig),
    "sine-corridor": (_draw_sine_corridor, SineCorridorConfig),
    "paper": (_draw_paper, PaperConfig),
}


def generate(name: str, seed: int, config=None, robot: RingParams | None = None, check: bool = True) -> Scene:
    """A solvable, non-trivial scene from generator ``name`` and ``seed`` (deterministic)."""
    if name not in GENERATORS:
        raise GrlsnamInputError("generator", name, f"unknown generator; choose from {sorted(GENERATORS)}")
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise GrlsnamInputError("seed", seed, "must be a non-negative integer")
    draw, cfg_type = GENERATORS[name]
    cfg = config or cfg_type()
    robot = robot or RingParams()
    rng = np.random.default_rng([int(seed), sum(map(ord, name))])
    r_min = robot.r_min
    for attempt in range(MAX_TRIES):
        bounds, start, goal, circles, meta = draw(rng, cfg, robot)
        try:
            scene = Scene(f"{name}-{seed}", bounds, start, goal, circles, None, robot,
                          meta={"generator": name, "seed": int(seed), "attempt": attempt, **meta})
        except GrlsnamInputError:
            continue
        if not check:
            return scene
        if not segment_clear(scene, start, start, robot.rest_radius + START_MARGIN):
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
