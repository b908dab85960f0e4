"""An episode of any method as it unfolded, from what its record (and its trace) holds: where the
robot was at each step (the ring's outline, else its disc or the point robot's margin), the
sensing window it had, what its belief map held by then, and the stage it was in. The GIF
(``render_nav.rollout_gif``), ``grlsnam show`` and ``report.html`` draw episodes through it.

Where each thing comes from (``Timeline.sources`` says which applied):

- robot: the record's ``rings`` (the navigator logs one every ``ring_log_every`` steps; between
  two, the last outline moves with the centre), else a disc of r_rest times the logged scale (the
  navigator's ``log["scale"]``, a record's per-step ``scale``) or of r_rest, else (``robot="point"``)
  the point robot's margin ``LocalConfig.point_margin`` round its centre;
- sensing windows: the record's ``sensing`` (``[{"t", "window": [cx, cy, half], "new": [...]}]``,
  when a method writes it), else the navigator's ``log["window"]`` (a query where the window
  changes), else every ``LocalConfig.T_y`` steps a window of half-size r_rest + d_hat at the centre
  (the local loop's and the deep-RL environments' rule, reconstructed); a record without
  ``sensed_true_obstacles`` (the A* references) sensed nothing: its belief is the true map;
- belief map: the step each true circle was first sensed is the record's ``sensing[..]["new"]``,
  else the first window that reaches it (``BeliefMap.sense`` replayed noise-free on those windows,
  raster cells too), never earlier than that and limited to what the record's
  ``sensed_true_obstacles`` says was ever sensed (under a miss rate the replay can be early);
- stage: the record's ``stage_frames`` with a ``t`` each, else those frames indexed by the
  navigator's ``log["stage"]``; none when the record keeps no frames.
"""

from __future__ import annotations

import bisect
import math

import numpy as np

from ..navigation.local_loop import LocalConfig
from ..navigation.sensing import BeliefMap

NEVER = np.iinfo(np.int64).max


def _points(rows) -> np.ndarray:
    """(N, 2) floats from a JSON list of points (a null coordinate, a non-finite number, is NaN)."""
    if not rows:
        return np.zeros((0, 2))
    return np.array([[np.nan if v is None else float(v) for v in p] for p in rows], dtype=np.float64).reshape(-1, 2)


def _ffill(p: np.ndarray) -> np.ndarray:
    """Non-finite rows (a numerical ending) take the last finite position."""
    p = p.copy()
    ok = np.all(np.isfinite(p), axis=1)
    if not ok.any():
        return np.zeros_like(p)
    last = p[np.argmax(ok)]
    for i in range(len(p)):
        if ok[i]:
            last = p[i]
        else:
            p[i] = last
    return p


class Timeline:
    """The state of an episode at any step t (0 = the start, ``end`` = the last step).

    ``robot``: the method's robot kind, ``"point"`` for the ``-point`` variants (their drawn body is
    the safety margin round the point), else the disc or ring."""

    def __init__(self, scene, episode: dict, robot: str = "disc"):
        self.scene, self.ep = scene, episode
        r = scene.robot
        self.dt = float(r.dt)
        self.traj = _ffill(_points(episode.get("trajectory")))
        if not len(self.traj):
            self.traj = np.asarray(scene.start, dtype=np.float64).reshape(1, 2)
        log = episode.get("log") or {}
        self.log = log
        if log.get("t") and len(log["t"]) == len(self.traj) - 1:
            self.step_of = np.concatenate([[0], np.asarray(log["t"], dtype=np.int64)])
        else:
            self.step_of = np.arange(len(self.traj), dtype=np.int64)
        self.end = int(self.step_of[-1])
        self._steps = self.step_of.tolist()
        self.sources = {}
        self._body(robot)
        self._windows()
        self._belief()
        self._stages()

    # ------------------------------------------------------------------ the robot
    def _body(self, robot: str):
        r = self.scene.robot
        self.rings = [g for g in (self.ep.get("rings") or []) if g.get("points")]
        self.ring_t = np.array([int(g["t"]) for g in self.rings], dtype=np.int64)
        scale = None
        if self.log.get("scale") and len(self.log["scale"]) == len(self.traj) - 1:
            s = np.array([np.nan if v is None else v for v in self.log["scale"]], dtype=np.float64)
            for i in range(1, len(s)):   # a numerical ending's NaN (strict JSON: null): the last finite scale
                if not np.isfinite(s[i]):
                    s[i] = s[i - 1]
            scale = np.concatenate([[s[0]], s])
        elif isinstance(self.ep.get("scale"), list) and len(self.ep["scale"]) == len(self.traj):
            scale = np.asarray(self.ep["scale"], dtype=np.float64)
        if robot == "point":
            self.kind, self.radius = "point", np.full(len(self.traj), LocalConfig().point_margin)
            self.label = f"point robot, its {LocalConfig().point_margin:g} m margin"
        elif self.rings:
            self.kind, self.radius = "ring", r.rest_radius * (scale if scale is not None else np.ones(len(self.traj)))
            self.label = "ring"
        else:
            self.kind = "disc"
            self.radius = r.rest_radius * (scale if scale is not None else np.ones(len(self.traj)))
            self.label = (f"disc r_rest = {r.rest_radius:g} m x scale" if scale is not None
                          else f"disc r_rest = {r.rest_radius:g} m")
        self.sources["robot"] = self.label

    def index(self, t: int) -> int:
        """The trajectory row at step t (the last row at or before it)."""
        return min(max(bisect.bisect_right(self._steps, t) - 1, 0), len(self.traj) - 1)

    def indices(self, steps) -> np.ndarray:
        """:meth:`index` of each of ``steps``."""
        return np.clip(np.searchsorted(self.step_of, np.asarray(steps), side="right") - 1, 0, len(self.traj) - 1)

    def center(self, t: int) -> np.ndarray:
        return self.traj[self.index(t)]

    def outline(self, t: int, n: int = 48) -> np.ndarray:
        """The robot's boundary (K, 2) at step t: the last logged ring outline moved to the centre,
        else the disc (the point robot's margin) as an n-gon."""
        c = self.center(t)
        if self.kind == "ring":
            j = int(np.searchsorted(self.ring_t, t, side="right") - 1)
            j = max(j, 0)
            p = _ffill(_points(self.rings[j]["points"]))
            return p - self.center(int(self.ring_t[j])) + c
        a = np.linspace(0, 2 * np.pi, n, endpoint=False)
        return c + self.radius[self.index(t)] * np.stack([np.cos(a), np.sin(a)], 1)

    # ------------------------------------------------------------------ sensing
    def _windows(self):
        """``self.windows``: (W, 4) rows (t, cx, cy, half), in time order; ``self.senses``: whether
        the method senses at all (the A* references plan on the true map)."""
        r, ep = self.scene.robot, self.ep
        self.senses = "sensed_true_obstacles" in ep or "sensing" in ep or "window" in self.log
        rows, self.recorded_new = [], None
        if isinstance(ep.get("sensing"), list) and ep["sensing"]:
            self.recorded_new = []
            for q in ep["sensing"]:
                rows.append([int(q["t"]), *map(float, q["window"])])
                self.recorded_new.append([int(i) for i in q.get("new", [])])
            self.sources["windows"] = "recorded (the record's sensing)"
        elif self.log.get("window") and len(self.log["window"]) == len(self.traj) - 1:
            prev = None
            for t, w in zip(self.log["t"], self.log["window"]):
                if w is None or any(v is None for v in w):
                    continue
                if prev is None or w != prev:   # a query that moved the window, sensed before step t
                    rows.append([int(t) - 1, *map(float, w)])
                prev = w
            self.sources["windows"] = "the navigator's log"
        elif self.senses:
            cfg = LocalConfig()
            half = r.rest_radius + r.dhat
            for t in range(0, max(self.end, 1), cfg.T_y):
                c = self.center(t)
                rows.append([t, c[0], c[1], half])
            self.sources["windows"] = f"reconstructed: every T_y = {cfg.T_y} steps, half-size r_rest + d_hat"
        else:
            self.sources["windows"] = "none (senses nothing)"
        self.windows = np.array(rows, dtype=np.float64).reshape(-1, 4)

    def window(self, t: int):
        """(cx, cy, half) of the window the robot had at step t (None before the first query)."""
        if not len(self.windows):
            return None
        j = int(np.searchsorted(self.windows[:, 0], t, side="right") - 1)
        return None if j < 0 else self.windows[j, 1:]

    def _belief(self):
        """``first_sensed``: per true circle, the step it entered the belief map (NEVER: never);
        ``first_known_cell``: the same per raster cell (None without a raster)."""
        scene = self.scene
        n = len(scene.obstacles)
        first = np.full(n, NEVER, dtype=np.int64)
        occ = scene.occupancy
        cells = None if occ is None else np.full(occ.grid.shape, NEVER, dtype=np.int64)
        if not self.senses:   # it planned on the true map: it knew everything from the start
            first[:] = 0
            if cells is not None:
                cells[:] = 0
            self.sources["belief"] = "the true map (planned on it)"
        else:
            bm = BeliefMap(scene)
            for k, (t, cx, cy, half) in enumerate(self.windows):
                t = int(t)
                before = bm.sensed_true_obstacles()
                bm.sense(np.array([cx, cy]), float(half))
                if self.recorded_new is None:
                    new = bm.sensed_true_obstacles() & ~before
                    first[new] = t
                else:
                    idx = [i for i in self.recorded_new[k] if 0 <= i < n]
                    first[idx] = np.minimum(first[idx], t)
                if cells is not None:
                    cells[bm.known_cells & (cells == NEVER)] = t
            final = self.ep.get("sensed_true_obstacles")
            if isinstance(final, list) and len(final) == n:
                final = np.asarray(final, dtype=bool)
                first[~final] = NEVER                       # missed every time (sensing noise)
                first[final & (first == NEVER)] = self.end  # sensed, but by no window replayed here
            self.sources["belief"] = ("recorded (the record's sensing)" if self.recorded_new is not None
                                      else "replayed on the windows (BeliefMap, noise-free)")
        self.first_sensed = first
        self.first_known_cell = cells

    def sensed(self, t: int) -> np.ndarray:
        """Which true circles the belief map held at step t."""
        return self.first_sensed <= t

    def known_occupied(self, t: int):
        """The raster's known occupied cells at step t (None without a raster)."""
        if self.first_known_cell is None:
            return None
        return self.scene.occupancy.grid & (self.first_known_cell <= t)

    # ------------------------------------------------------------------ stages
    def _stages(self):
        frames = [f for f in (self.ep.get("stage_frames") or []) if "corners" in f and "exit" in f]
        self.frames, self.frame_t = frames, None
        if frames and all("t" in f for f in frames):
            self.frame_t = np.array([int(f["t"]) for f in frames], dtype=np.int64)
            self.sources["stages"] = "recorded (stage_frames with their steps)"
        elif frames and self.log.get("stage") and len(self.log["stage"]) == len(self.traj) - 1:
            by_index = {int(f.get("index", k)): k for k, f in enumerate(frames)}
            rows = [by_index.get(int(s), -1) for s in self.log["stage"]]
            self._stage_rows = np.array([rows[0], *rows], dtype=np.int64)
            self.sources["stages"] = "the navigator's log"
        else:
            self.frames = []
            self.sources["stages"] = "none recorded"

    def stage(self, t: int):
        """(the current stage frame, the exits of the stages before it) at step t; (None, []) when
        no stage is known."""
        if not self.frames:
            return None, []
        if self.frame_t is not None:
            j = int(np.searchsorted(self.frame_t, t, side="right") - 1)
        else:
            j = int(self._stage_rows[self.index(t)])
        if j < 0:
            return None, []
        return self.frames[j], [f["exit"] for f in self.frames[:j]]

    # ------------------------------------------------------------------ frames
    def plan(self, speed: float = 1.0, max_frames: int = 300, min_ms: int = 20):
        """The frames of an animation at ``speed`` x real time: (steps to draw, ms per frame, the
        speed-up the frames really give). A GIF counts time in 10 ms units and players stretch a
        delay below 20 ms, so the step stride is the smallest one (at most ``max_frames`` frames)
        whose frame lasts a whole number of 10 ms at that speed, when one is near."""
        if not speed > 0:
            raise ValueError(f"speed: must be > 0 (got {speed})")
        s0 = max(1, math.ceil(self.end / max(max_frames - 1, 1)), math.ceil(min_ms / 1000 * speed / self.dt))
        stride = s0
        for s in range(s0, s0 + 200):
            cs = s * self.dt * 100 / speed
            if abs(cs - round(cs)) < 1e-6:
                stride = s
                break
        ms = max(min_ms, 10 * round(stride * self.dt * 100 / speed))
        steps = list(range(0, self.end + 1, stride))
        if steps[-1] != self.end:
            steps.append(self.end)
        return steps, int(ms), stride * self.dt * 1000 / ms


def speed_words(speed: float) -> str:
    """'real time' or '3x real time' (the speed-up as a title states it)."""
    return "real time" if abs(speed - 1) < 1e-9 else f"{speed:.3g}x real time"
