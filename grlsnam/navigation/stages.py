"""Online stage manager: stage frames chained toward the goal, exits chosen from the *sensed* map.

At a stage start the manager plans a shortest path on the known map (known circles, known raster
cells, world bounds as walls; unknown space counts as free) over cells with clearance >= r_min
(+ ``margin`` first, when one is set), with a cost that prefers roomy passages
(1 + w (r_rest/c - 1)_+^2). The stage frame is a
L x W rectangle (default 2.6 x 2.0 m) from the stage start along the path's heading; the exit is
the path point at arc length L - overlap/2 (so it lies in the overlap with the next frame),
and the frame is oriented from the stage start towards it. The stage advances when the robot is within ``advance`` of the
exit; it re-plans when newly sensed obstacles lie near the planned path (within r_rest + margin
plus a cell diagonal: only there can they block the path or change its cost; an addition farther
away leaves the plan optimal), and whenever a circle left the map (under sensing noise only). The last stage's exit is the goal. It reads nothing but the :class:`~grlsnam.navigation.sensing.BeliefMap`.

Under sensing noise (when every look re-measures the circles in view), a known map with no path is
planned again without the circles seen only once (a false positive is never seen twice): a *tentative* path, which takes the robot to look at them
again, so that a phantom blocking the way is retracted (``MapUncertainty.retract_after``) or a true
circle confirmed; a tentative stage re-plans at every change of the map. (Before, the robot drove
straight at the goal and could stall there for the rest of the episode behind phantoms it no
longer saw.) Without noise every detection is a true circle, and nothing changes.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import warp as wp

from ..errors import GrlsnamInputError
from ..physics.state import HostMirror
from ..world.grid_path import clearance_map, shortest_path
from ..world.scene import Occupancy
from .sensing import BeliefMap


@dataclass(frozen=True)
class StageConfig:
    length: float = 2.6
    width: float = 2.0
    overlap: float = 0.3
    advance: float = 0.45
    lookahead: float = 0.6
    resolution: float = 0.05
    roominess_weight: float = 2.0
    # > 0: first try passages with clearance >= r_min + margin, the narrower ones only if none is
    # left. 0 (the default since the paper-protocol work): one plan over every passage the ring
    # fits at its minimum scale, the roominess cost alone preferring the wider ones (a hard margin
    # sent the ring round whole clusters to avoid a gap a few cm narrower than r_min + margin)
    margin: float = 0.0
    back_margin: float = 0.2
    tentative_plans: bool = True   # under noise: a closed map is planned again without circles seen once

    def __post_init__(self):
        if not isinstance(self.tentative_plans, bool):
            raise GrlsnamInputError("stage.tentative_plans", self.tentative_plans, "must be true or false")


@dataclass
class Stage:
    index: int
    start: np.ndarray
    exit: np.ndarray
    axis: np.ndarray          # unit heading of the frame
    corners: np.ndarray       # (4, 2) frame rectangle
    path: np.ndarray          # (M, 2) planned path on the known map (from start to goal)
    is_last: bool
    feasible: bool            # False when the known map had no path (then straight to the goal)
    exit_index: int = 0       # index of the exit on ``path``
    tentative: bool = False   # the path ignores circles seen only once (noise only; see the module doc)


class KnownOccupancy:
    """Known obstacles rasterised over the world bounds (cell blocked if its centre is inside).

    The known map mostly grows, so each call rasterises just the circles added since the last one;
    if earlier circles changed (under sensing noise: re-measured, clipped, retracted) it starts over. The result is
    the same grid as rasterising every known circle afresh."""

    def __init__(self, belief: BeliefMap, resolution: float):
        self.belief, self.resolution = belief, resolution
        b = belief.scene.bounds
        self.w = max(1, int(round((b[2] - b[0]) / resolution)))
        self.h = max(1, int(round((b[3] - b[1]) / resolution)))
        self.xs = b[0] + (np.arange(self.w) + 0.5) * resolution
        self.ys = b[1] + (np.arange(self.h) + 0.5) * resolution
        self._circles = np.zeros((self.h, self.w), dtype=bool)
        self._done = np.zeros((0, 3))   # the circles rasterised so far

    def _rasterise(self, circles: np.ndarray, grid: np.ndarray):
        """Mark the cells of ``grid`` whose centres lie inside one of ``circles``."""
        b, res = self.belief.scene.bounds, self.resolution
        for cx, cy, r in circles:
            i0, i1 = max(0, int((cx - r - b[0]) / res)), min(self.w, int((cx + r - b[0]) / res) + 2)
            j0, j1 = max(0, int((cy - r - b[1]) / res)), min(self.h, int((cy + r - b[1]) / res) + 2)
            if i0 < i1 and j0 < j1:
                dx2 = (self.xs[i0:i1] - cx) ** 2
                dy2 = (self.ys[j0:j1] - cy) ** 2
                grid[j0:j1, i0:i1] |= dy2[:, None] + dx2[None, :] <= r * r

    def grid_without(self, drop: np.ndarray) -> Occupancy:
        """The known occupancy without the circle rows in ``drop`` (rasterised afresh; the
        incremental grid is left as it is)."""
        grid = np.zeros_like(self._circles)
        self._rasterise(self.belief.map_circles()[~drop], grid)
        return self._with_raster(grid)

    def _with_raster(self, circles_grid: np.ndarray) -> Occupancy:
        grid = circles_grid.copy()
        kr = self.belief.known_raster
        if kr is not None and kr.grid.any():
            gx, gy = np.meshgrid(self.xs, self.ys)
            grid |= kr.occupied_at(np.stack([gx.ravel(), gy.ravel()], 1)).reshape(self.h, self.w)
        return Occupancy(grid, self.resolution, self.belief.scene.bounds[:2].copy())

    def grid(self) -> Occupancy:
        known = self.belief.map_circles()
        n = len(self._done)
        if n > len(known) or not np.array_equal(known[:n], self._done):
            self._circles[:] = False
            n = 0
        if len(known) > n:
            self._rasterise(known[n:], self._circles)
            self._done = known.copy()
        return self._with_raster(self._circles)


class StageManager:
    def __init__(self, belief: BeliefMap, goal, rest_radius: float, r_min: float, config: StageConfig = StageConfig()):
        self.belief = belief
        self.goal = np.asarray(goal, dtype=np.float64)
        self.rest_radius, self.r_min, self.cfg = rest_radius, r_min, config
        self.stage: Stage | None = None
        self.history: list[Stage] = []
        self._planned_version = -1
        self._seen_additions = 0
        self._seen_removals = 0
        self.replans = 0
        self._occ = None
        self._clear = None
        self._known = KnownOccupancy(belief, config.resolution)

    # ------------------------------------------------------------------ planning
    def _search(self, occ: Occupancy, clear: np.ndarray, position: np.ndarray):
        """The cheapest path on ``occ`` (its clearance map ``clear``), or None."""
        h, w = clear.shape
        ix, iy = np.clip(np.floor((position - occ.origin) / occ.resolution).astype(int), 0, [w - 1, h - 1])
        cost = 1.0 + self.cfg.roominess_weight * np.maximum(0.0, self.rest_radius / np.maximum(clear, 1e-3) - 1.0) ** 2
        for need in dict.fromkeys((self.r_min + self.cfg.margin, self.r_min)):  # with a margin first, if any
            free = clear >= need
            free[max(0, iy - 1):iy + 2, max(0, ix - 1):ix + 2] |= ~occ.grid[max(0, iy - 1):iy + 2, max(0, ix - 1):ix + 2]
            path = shortest_path(occ, position, self.goal, free=free, cost=np.minimum(cost, 50.0))
            if path is not None:
                return path
        return None

    def _plan_path(self, position: np.ndarray):
        """(path, feasible, tentative) on the known map (the module doc: the tentative plan)."""
        occ = self._known.grid()
        clear = clearance_map(occ)
        self._occ, self._clear = occ, clear
        path = self._search(occ, clear, position)
        tentative = False
        once = self.belief.seen_once() if path is None and self.cfg.tentative_plans else None
        if once is not None and once.any():
            trusted = self._known.grid_without(once)
            path = self._search(trusted, clearance_map(trusted), position)
            tentative = path is not None
        if path is None:
            return np.vstack([position, self.goal]), False, False
        pts = path.points.copy()
        pts[0] = position
        pts[-1] = self.goal
        return pts, True, tentative

    def _make_stage(self, index: int, position: np.ndarray) -> Stage:
        cfg = self.cfg
        path, feasible, tentative = self._plan_path(position)
        seg = np.linalg.norm(np.diff(path, axis=0), axis=1)
        arc = np.concatenate([[0.0], np.cumsum(seg)])
        reach = cfg.length - cfg.overlap / 2
        k = int(np.searchsorted(arc, reach, side="left"))
        is_last = k >= len(path) - 1
        k = min(k, len(path) - 1)
        exit_pt = self.goal.copy() if is_last else path[k]
        axis = exit_pt - position
        norm = np.linalg.norm(axis)
        axis = axis / norm if norm > 1e-9 else np.array([1.0, 0.0])
        normal = np.array([-axis[1], axis[0]])
        o = position - axis * cfg.back_margin
        corners = np.array([o + normal * cfg.width / 2, o + axis * cfg.length + normal * cfg.width / 2,
                            o + axis * cfg.length - normal * cfg.width / 2, o - normal * cfg.width / 2])
        return Stage(index, position.copy(), exit_pt.copy(), axis, corners, path, bool(is_last), feasible,
                     len(path) - 1 if is_last else k, tentative)

    def waypoint(self, position, lookahead: float) -> np.ndarray:
        """The frame policy's waypoint: the point ``lookahead`` metres along the stage path beyond
        the robot's nearest path point, never past the stage exit (paper A.5: pi_f generates
        waypoints for shape control). Following it avoids the local minima of pulling straight at
        an exit that lies behind an obstacle."""
        st = self.stage
        path = st.path[: st.exit_index + 1]
        if len(path) < 2:
            return st.exit.copy()
        i = int(np.argmin(np.linalg.norm(path - np.asarray(position), axis=1)))
        seg = np.linalg.norm(np.diff(path[i:], axis=0), axis=1)
        arc = np.concatenate([[0.0], np.cumsum(seg)])
        j = i + int(np.searchsorted(arc, lookahead, side="left"))
        if j >= len(path) - 1:
            return st.exit.copy()
        return path[j].copy()

    # ------------------------------------------------------------------ stepping
    def update(self, position, allow_replan: bool = True) -> tuple[Stage, bool]:
        """The current stage for the robot at ``position``; second value True when it changed."""
        position = np.asarray(position, dtype=np.float64)
        if self.stage is None:
            return self._start(0, position), True
        st = self.stage
        if not st.is_last and np.linalg.norm(position - st.exit) < self.cfg.advance:
            return self._start(st.index + 1, position), True
        if allow_replan and self.belief.version != self._planned_version:
            # re-plan when something new lies near the planned path (it may block the exit or
            # change the passage cost; far-away additions change nothing), and whenever a circle
            # left the map (under noise: a retracted false positive may open a shorter way anywhere)
            self._planned_version = self.belief.version
            removed = self.belief.removals != self._seen_removals
            self._seen_removals = self.belief.removals
            if not self._additions_touch_path(st) and not removed and not st.tentative:
                return st, False
            new = self._make_stage(st.index, position)
            self.replans += 1
            changed = np.linalg.norm(new.exit - st.exit) > 1e-9
            self.stage = new
            self.history[-1] = new
            return new, changed
        return st, False

    def _additions_touch_path(self, st: Stage) -> bool:
        adds = self.belief.additions[self._seen_additions:]
        self._seen_additions = len(self.belief.additions)
        if not adds:
            return False
        new = np.vstack(adds)
        # a cell's passage cost and feasibility depend on its clearance only below r_rest (the
        # cost is 1 from there on, and both feasibility thresholds are smaller): additions farther
        # than that from every path cell (plus a cell diagonal for the raster) leave the path's
        # cost unchanged and can only make other paths dearer, so the plan stays optimal
        reach = self.rest_radius + self.cfg.margin + np.sqrt(2.0) * self.cfg.resolution
        d = np.linalg.norm(st.path[None, :, :] - new[:, None, :2], axis=2).min(axis=1) - new[:, 2]
        return bool(np.any(d < reach))

    @property
    def clearance_map(self):
        """(occupancy, clearance) of the known map as of the last plan (None before the first)."""
        return None if self._clear is None else (self._occ, self._clear)

    def free_clearance(self, position) -> float:
        """Clearance of the known map at ``position`` (as of the last plan), in metres."""
        if self._clear is None:
            return np.inf
        occ = self._occ
        h, w = self._clear.shape
        ix = min(max(int(math.floor((float(position[0]) - occ.origin[0]) / occ.resolution)), 0), w - 1)
        iy = min(max(int(math.floor((float(position[1]) - occ.origin[1]) / occ.resolution)), 0), h - 1)
        return float(self._clear[iy, ix])

    def _start(self, index: int, position: np.ndarray) -> Stage:
        self._planned_version = self.belief.version
        self._seen_additions = len(self.belief.additions)
        self._seen_removals = self.belief.removals
        self.stage = self._make_stage(index, position)
        self.history.append(self.stage)
        return self.stage


class ClearanceStack:
    """The last-plan clearance maps of B stage managers, each in its robot's slice of one padded
    (B, H, W) stack (H, W the largest grid), looked up for all robots at once
    (:meth:`StageManager.free_clearance` per robot, vectorised). The stack and each robot's grid
    (origin, cell size, width x height) are Warp arrays with numpy mirrors: the navigator's
    adaptation kernel reads the same maps (``arrays``)."""

    def __init__(self, managers: list[StageManager]):
        self.managers = managers
        B = len(managers)
        shapes = np.array([(m._known.w, m._known.h) for m in managers], dtype=np.int32)
        w, h = shapes.max(axis=0)
        self._stack = HostMirror.of(np.full((B, h, w), np.inf), wp.float64)
        self._origin = HostMirror.of(np.array([m.belief.scene.bounds[:2] for m in managers], dtype=np.float64),
                                     wp.vec2d)
        self._res = HostMirror.of(np.array([m.cfg.resolution for m in managers], dtype=np.float64), wp.float64)
        self._shape = HostMirror.of(shapes, wp.vec2i)
        self._source = [None] * B
        self._dirty = False

    @property
    def stack(self) -> np.ndarray:
        return self._stack.host

    @property
    def arrays(self) -> tuple:
        """(stack, origin, resolution, (w, h)) as Warp arrays, for the kernels."""
        return self._stack.dev, self._origin.dev, self._res.dev, self._shape.dev

    def refresh(self, b: int) -> bool:
        """Copy robot b's map if it planned since the last refresh; returns whether it did
        (the host copy changed: ``push`` sends it to the device)."""
        cm = self.managers[b].clearance_map
        if cm is not None and cm[1] is not self._source[b]:
            h, w = cm[1].shape
            self.stack[b, :h, :w] = cm[1]
            self._source[b] = cm[1]
            self._dirty = True
            return True
        return False

    def push(self):
        """Send the maps refreshed since the last push (nothing to do on the CPU)."""
        if self._dirty:
            self._stack.push()
            self._dirty = False

    def lookup(self, positions: np.ndarray) -> np.ndarray:
        """Clearance of each robot's known map at its position (B,), as ``free_clearance``."""
        w, h = self._shape.host[:, 0], self._shape.host[:, 1]
        origin, res = self._origin.host, self._res.host
        ix = np.clip(np.floor((positions[:, 0] - origin[:, 0]) / res).astype(np.int64), 0, w - 1)
        iy = np.clip(np.floor((positions[:, 1] - origin[:, 1]) / res).astype(np.int64), 0, h - 1)
        return self.stack[np.arange(len(positions)), iy, ix]
