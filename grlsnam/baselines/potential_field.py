"""Staged potential field (Khatib): attraction to the stage waypoint, repulsion from sensed
obstacles, the walls and the current stage frame's bounds, speed saturation and emergency braking. A local minimum ends as
``stuck`` through the shared termination rules, never as an endless loop."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .local import Controller


@dataclass
class PotentialField(Controller):
    k_att: float = 3.0         # k_att, k_rep: chosen by python -m eval.studies.tune_baselines (docs/baselines.md)
    k_rep: float = 0.005
    d0: float = 0.3            # influence distance of the repulsion
    brake_distance: float = 0.05
    v_max: float = 0.8
    name: str = "potential-field"

    def control(self, x, v, waypoint, goal, world, dt):
        e = waypoint - x
        f = self.k_att * e
        n = np.linalg.norm(f)
        if n > self.v_max:
            f *= self.v_max / n
        d, g = world.obstacles(x, self.body + self.d0)
        d = d - self.body
        near = d < self.d0
        dd = np.maximum(d[near], 1e-3)
        rep = (self.k_rep * (1.0 / dd - 1.0 / self.d0) / dd**2)[:, None] * g[near]
        u = f + rep.sum(axis=0)
        if self.stage is not None:  # keep the centre inside the stage frame: its edges repel the centre
            sd, sg = frame_distances(self.stage.corners, x)
            fn = sd < self.d0
            fd = np.clip(sd[fn], 0.05, None)
            u = u + ((self.k_rep * (1.0 / fd - 1.0 / self.d0) / fd**2)[:, None] * sg[fn]).sum(axis=0)
        braked = False
        for di, gi in zip(d, g):  # emergency braking: no velocity into an obstacle that is too close
            if di < self.brake_distance and u @ gi < 0:
                u = u - (u @ gi) * gi
                braked = True
        return u, {"braked": braked, "n_near": int(near.sum())}


def frame_distances(corners: np.ndarray, x) -> tuple[np.ndarray, np.ndarray]:
    """Distances from x to the edges of a convex quadrilateral and the inward unit normals.
    Outside the frame the distance is negative (the repulsion then pushes back in)."""
    c = np.asarray(corners, dtype=np.float64)
    centre = c.mean(axis=0)
    ds, gs = [], []
    for i in range(4):
        a, b = c[i], c[(i + 1) % 4]
        e = b - a
        n = np.array([-e[1], e[0]]) / max(np.linalg.norm(e), 1e-12)
        if (centre - a) @ n < 0:
            n = -n
        ds.append((x - a) @ n)
        gs.append(n)
    return np.array(ds), np.array(gs)
