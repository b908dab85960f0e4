"""Global grid references on the *true* map (paper G.2): rigid A* and deformable A*.

Both use :func:`grlsnam.world.grid_path.shortest_path` (8-connected, no corner cutting, SciPy's
Dijkstra: optimal, i.e. A* with a zero heuristic) on the true occupancy at 0.05 m.
* rigid A*: cells whose exact clearance is at least r_rest + plan_margin (the ring as a rigid disc);
* deformable A*: cells whose *exact* clearance (``Scene.clearance`` at the cell centre) is at least
  r_min + plan_margin, edge cost l(u, v)(1 + beta/2 (phi(c_u) + phi(c_v))),
  phi(c) = lambda max(0, r_rest/(c + eps) - 1)^2.
The path is followed at the navigator's speed limit (v_max, accelerating at a_max) with the
ring's scale s(x) = clip((c(x) - m)/r_rest, s_min, 1) from the exact clearance c(x) at each
position, so it never collides: its clearance is m where s > s_min and c(x) - r_min >= plan_margin
minus the chord sag between cell centres (< 3 mm for circles of radius >= 0.2 m) where s = s_min.
No path ends the episode with termination ``no-path``. They read the whole true map: mapping
ratio 1. The SPL reference is :func:`grlsnam.world.any_angle.reference_length` (the any-angle
shortest path at r_min, on circle worlds never longer than these grid plans' paths but for its
polygon's 0.12 %).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..navigation.episode import summarize
from ..world.grid_path import shortest_path
from ..world.scene import Scene
from .sensed_world import true_clearance


@dataclass(frozen=True)
class AStarConfig:
    resolution: float = 0.05
    beta: float = 2.0
    lam: float = 1.0
    eps: float = 1e-3
    v_max: float = 0.8
    a_max: float = 2.0
    scale_margin: float = 0.02
    plan_margin: float = 0.01   # m beyond r_rest (rigid) or r_min (deformable) at every cell centre of the path


def deformable_cost(clear: np.ndarray, r_rest: float, beta: float, lam: float, eps: float) -> np.ndarray:
    phi = lam * np.maximum(0.0, r_rest / (clear + eps) - 1.0) ** 2
    return 1.0 + beta * phi


def exact_clearance_map(scene: Scene, occ) -> np.ndarray:
    """The exact distance from every cell centre of ``occ`` to the nearest obstacle or bound."""
    gx, gy = occ.cell_centres()
    pts = np.stack([gx.ravel(), gy.ravel()], 1)
    chunk = max(1, 2_000_000 // max(1, len(scene.obstacles)))  # bounded (points x obstacles) temporaries
    out = np.concatenate([scene.clearance(pts[i:i + chunk]) for i in range(0, len(pts), chunk)])
    return np.maximum(out.reshape(gx.shape), 0.0)


def plan(scene: Scene, rigid: bool, cfg: AStarConfig = AStarConfig()):
    """The grid path (or None) and the clearance map it was planned on: the exact clearance of the
    cell centres, with a bound plan_margin above r_rest (rigid) or r_min (deformable)."""
    occ = scene.occupancy_grid(cfg.resolution)
    clear = exact_clearance_map(scene, occ)
    r = scene.robot
    margin = cfg.plan_margin
    if rigid:
        return shortest_path(occ, scene.start, scene.goal, free=clear >= r.rest_radius + margin), occ, clear
    cost = deformable_cost(clear, r.rest_radius, cfg.beta, cfg.lam, cfg.eps)
    return shortest_path(occ, scene.start, scene.goal, free=clear >= r.r_min + margin, cost=np.minimum(cost, 1e6)), occ, clear


def time_parameterise(points: np.ndarray, dt: float, v_max: float, a_max: float) -> np.ndarray:
    """Positions every dt along a polyline, accelerating at a_max to v_max and braking to stop."""
    seg = np.linalg.norm(np.diff(points, axis=0), axis=1)
    arc = np.concatenate([[0.0], np.cumsum(seg)])
    total = arc[-1]
    s, v, out = 0.0, 0.0, [0.0]
    while s < total - 1e-9:
        v_stop = np.sqrt(max(0.0, 2 * a_max * (total - s)))
        v = min(v + a_max * dt, v_max, max(v_stop, a_max * dt))
        s = min(total, s + v * dt)
        out.append(s)
    x = np.interp(out, arc, points[:, 0])
    y = np.interp(out, arc, points[:, 1])
    return np.stack([x, y], 1)


def run_astar(scene: Scene, rigid: bool, cfg: AStarConfig = AStarConfig()) -> dict:
    method = "rigid-astar" if rigid else "deform-astar"
    r = scene.robot
    path, occ, clear = plan(scene, rigid, cfg)
    if path is None:
        return summarize(scene, method, [scene.start], [], "no-path", 0, r.dt, 1.0, min_scale=1.0)
    pts = path.points.copy()
    pts[0], pts[-1] = scene.start, scene.goal
    traj = time_parameterise(pts, r.dt, cfg.v_max, cfg.a_max)
    if rigid:
        scale = np.ones(len(traj))
    else:  # the scale from the exact clearance where the ring is, not from its grid cell
        scale = np.clip((scene.clearance(traj) - cfg.scale_margin) / r.rest_radius, r.s_min, 1.0)
    radius = r.rest_radius * scale
    ct = true_clearance(scene, traj, radius)
    term = "success"
    hit = np.nonzero(ct < 0)[0]
    steps = len(traj) - 1
    if len(hit):
        term, steps = "collision", int(hit[0])
        traj, ct, scale = traj[: hit[0] + 1], ct[: hit[0] + 1], scale[: hit[0] + 1]
    return summarize(scene, method, traj, ct, term, steps, r.dt, 1.0, min_scale=float(scale.min()),
                     plan_length=path.length)
