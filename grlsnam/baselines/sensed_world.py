"""What a local method may read: the robot's :class:`~grlsnam.navigation.sensing.BeliefMap` plus the world
bounds (known to every method), as distances and gradients for a disc of radius r."""

from __future__ import annotations

import numpy as np

from ..physics import raster_sdf_at
from ..world.scene import Scene
from ..navigation.sensing import BeliefMap


def wall_distances(bounds, x):
    """Distances to the four walls and their gradients (inward normals)."""
    d = np.array([x[0] - bounds[0], bounds[2] - x[0], x[1] - bounds[1], bounds[3] - x[1]])
    g = np.array([[1.0, 0.0], [-1.0, 0.0], [0.0, 1.0], [0.0, -1.0]])
    return d, g


class SensedWorld:
    def __init__(self, belief: BeliefMap):
        self.belief = belief
        self.bounds = belief.scene.bounds

    def obstacles(self, x, radius: float):
        """Surface distances (n,) from x and unit gradients (n, 2) of every *sensed* obstacle within
        ``radius``: known circles one by one, the known raster as its nearest surface, the walls."""
        x = np.asarray(x, dtype=np.float64)
        bm = self.belief
        ds, gs = [], []
        idx = bm.near(x, radius)
        if len(idx):
            c = bm.known[idx]
            diff = x - c[:, :2]
            dist = np.linalg.norm(diff, axis=1)
            ds.append(dist - c[:, 2])
            gs.append(diff / np.maximum(dist, 1e-9)[:, None])
        sdf = bm.raster_sdf()
        if sdf is not None and bm.known_raster.grid.any():
            occ = bm.raster
            d, g = raster_sdf_at(sdf, occ.origin, occ.resolution, x[None])
            if d[0] < radius:
                n = np.linalg.norm(g[0])
                ds.append(d)
                gs.append((g / max(n, 1e-9)))
        dw, gw = wall_distances(self.bounds, x)
        keep = dw < radius
        ds.append(dw[keep])
        gs.append(gw[keep])
        return np.concatenate(ds), np.concatenate(gs).reshape(-1, 2)

    def clearance(self, x, radius_limit: float = 5.0) -> float:
        d, _ = self.obstacles(x, radius_limit)
        return float(d.min()) if len(d) else radius_limit


def true_clearance(scene: Scene, points, body_radius) -> np.ndarray:
    """Clearance of discs of ``body_radius`` (scalar or per point) at ``points`` to the true map and walls."""
    return scene.clearance(points) - body_radius
