"""Staged dynamic window approach (Fox et al. 1997) for a unicycle (v, omega).

Samples inside the dynamic window are rolled out over a horizon; the cost weighs heading to the
waypoint, distance to it, speed and clearance to *sensed* obstacles (rollouts that hit one are
inadmissible). The window is centred on the robot's *actual* speed (the loop's velocity, which
lags a command by a_max), every rollout point is checked, and a sample is admissible only with
``clear_min`` of clearance on the sensed map. Known fix for freezing when the waypoint is straight
behind an obstacle: if no admissible sample moves forward (or the best one barely does) while the
waypoint is off to the side or behind, brake along the last admissible arc, then rotate in place
towards it once stopped (a rotation at speed would swing the velocity off the checked rollouts)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .local import Controller


@dataclass
class DWAController(Controller):
    v_max: float = 0.8
    w_max: float = 2.0
    a_v: float = 2.0
    a_w: float = 6.0
    horizon: float = 1.2
    sim_dt: float = 0.1
    n_v: int = 7
    n_w: int = 15
    w_heading: float = 0.5      # w_heading, w_speed: chosen by python -m eval.studies.tune_baselines (docs/baselines.md)
    w_dist: float = 1.0
    w_speed: float = 0.6
    w_clear: float = 1.0
    clear_soft: float = 0.04    # clearance below this is penalised
    clear_min: float = 0.01     # admissible rollouts keep this much clearance on the sensed map
    name: str = "dwa"

    def reset(self, scene, body_radius, a_max=np.inf):
        super().reset(scene, body_radius, a_max)
        d = scene.goal - scene.start
        self.theta = float(np.arctan2(d[1], d[0]))
        self.v = 0.0
        self.w = 0.0
        self.curvature = 0.0   # w / v of the last command that moved: its arc was checked clear

    def _clearance(self, world, x, pts, reach):
        """Min clearance of the disc along each rollout (S, M, 2) to the sensed circles, raster and walls."""

        bm = world.belief
        flat = pts.reshape(-1, 2)
        best = np.full(len(flat), np.inf)
        idx = bm.near(x, reach)
        if len(idx):
            c = bm.known[idx]
            d = np.linalg.norm(flat[:, None, :] - c[None, :, :2], axis=2) - c[None, :, 2]
            best = np.minimum(best, d.min(axis=1))
        sdf = bm.raster_sdf()
        if sdf is not None and bm.known_raster.grid.any():
            from ..physics import raster_sdf_at

            best = np.minimum(best, raster_sdf_at(sdf, bm.raster.origin, bm.raster.resolution, flat)[0])
        b = world.bounds
        wall = np.minimum.reduce([flat[:, 0] - b[0], b[2] - flat[:, 0], flat[:, 1] - b[1], b[3] - flat[:, 1]])
        best = np.minimum(best, wall)
        return best.reshape(pts.shape[:2]).min(axis=1) - self.body

    def control(self, x, vel, waypoint, goal, world, dt):
        self.v = min(float(np.linalg.norm(vel)), self.v_max)  # the speed the robot really has
        vs = np.linspace(max(0.0, self.v - self.a_v * dt), min(self.v_max, self.v + self.a_v * dt), self.n_v)
        ws = np.linspace(max(-self.w_max, self.w - self.a_w * dt), min(self.w_max, self.w + self.a_w * dt), self.n_w)
        to_wp = waypoint - x
        want = np.arctan2(to_wp[1], to_wp[0])
        best = None
        any_forward = False
        # every sample's rollout at once: (n_v * n_w, n_steps, 2) points against the sensed obstacles
        V, W = np.meshgrid(vs, ws, indexing="ij")
        V, W = V.ravel(), W.ravel()
        n = int(round(self.horizon / self.sim_dt))
        th = self.theta + W[:, None] * self.sim_dt * np.arange(1, n + 1)[None, :]
        pts = x + np.cumsum(np.stack([np.cos(th), np.sin(th)], -1) * (V * self.sim_dt)[:, None, None], axis=1)
        reach = self.v_max * self.horizon + self.body + 1.0
        clear = self._clearance(world, x, pts, reach)
        to = waypoint - pts[:, -1]
        dist = np.linalg.norm(to, axis=1)
        goal_dir = np.where(dist > 0.05, np.arctan2(to[:, 1], to[:, 0]), want)
        err = np.abs(np.arctan2(np.sin(goal_dir - th[:, -1]), np.cos(goal_dir - th[:, -1])))
        cost = (self.w_heading * err + self.w_dist * dist - self.w_speed * V
                + self.w_clear * np.maximum(0.0, self.clear_soft - clear) / self.clear_soft)
        ok = clear > self.clear_min
        if ok.any():
            cost[~ok] = np.inf
            k = int(np.argmin(cost))
            best = (float(V[k]), float(W[k]))
            any_forward = bool(np.any(ok & (V > 0.05)))
        frozen = best is None or (not any_forward) or best[0] < 0.05
        if frozen:  # freeze fix: turn in place towards the free tangent closest to the waypoint
            d, g = world.obstacles(x, self.body + 0.3)
            target = want
            if len(d):
                n = g[int(np.argmin(d))]
                tangents = [np.array([-n[1], n[0]]), np.array([n[1], -n[0]])]
                wdir = np.array([np.cos(want), np.sin(want)])
                if wdir @ n < 0:  # the waypoint lies towards the obstacle: go round it
                    t = max(tangents, key=lambda tv: tv @ wdir)
                    target = float(np.arctan2(t[1], t[0]))
            err = np.arctan2(np.sin(target - self.theta), np.cos(target - self.theta))
            frozen = abs(err) > 0.05
        moving = self.v > self.a_v * dt  # cannot stop within this step
        rotate = frozen and not moving
        if frozen and moving:  # brake along the last admissible arc (checked clear), then turn
            v = max(0.0, self.v - self.a_v * dt)
            w = float(np.clip(self.curvature * v, -self.w_max, self.w_max))
        elif rotate:
            v, w = 0.0, float(np.clip(np.sign(err) * self.w_max, self.w - self.a_w * dt, self.w + self.a_w * dt))
        elif best is None:
            v, w = 0.0, 0.0
        else:
            v, w = best
        self.v, self.w = float(v), float(w)
        if not (frozen and moving) and self.v > 1e-6:
            self.curvature = self.w / self.v
        self.theta += self.w * dt
        u = self.v * np.array([np.cos(self.theta), np.sin(self.theta)])
        return u, {"v": self.v, "w": self.w, "rotate_in_place": bool(rotate), "waypoint": [float(waypoint[0]), float(waypoint[1])]}
