"""Each robot's obstacles (paper eq. 38's d_jk, Algorithm 1 line 4): up to N circles, padded with a
count, and an optional bilinear raster SDF."""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np
import warp as wp

from warp_kernels import types as wt

from .model import RingModel


@dataclass(frozen=True)   # the kernels' structs hold these very arrays: write into them, never rebind
class RingWorld:
    """Each robot's obstacles: up to N circles (padded, with a count) and an optional raster SDF."""

    obs_center: wp.array
    obs_radius: wp.array
    obs_count: wp.array
    sdf: wp.array
    raster_id: wp.array
    raster_origin: wp.array
    raster_res: wp.array

    @classmethod
    def build(cls, model: RingModel, circles: list, rasters: list | None = None, raster_ids=None) -> "RingWorld":
        """``circles[b]`` is an (n_b, 3) array of (cx, cy, r); ``rasters`` a list of
        ``(sdf[H, W], origin(x0, y0), resolution)`` and ``raster_ids[b]`` an index or -1."""
        batch = len(circles)
        circles = [np.asarray(c, dtype=np.float64).reshape(-1, 3) for c in circles]
        n_max = max([1] + [len(c) for c in circles])
        centers = np.zeros((batch, n_max, 2))
        radii = np.ones((batch, n_max))
        counts = np.zeros(batch, dtype=np.int32)
        for b, c in enumerate(circles):
            counts[b] = len(c)
            centers[b, : len(c)] = c[:, :2]
            radii[b, : len(c)] = c[:, 2]
        rasters = rasters or []
        if rasters:
            h = max(r[0].shape[0] for r in rasters)
            w = max(r[0].shape[1] for r in rasters)
            stack = np.zeros((len(rasters), h, w))
            for i, (sdf, _, _) in enumerate(rasters):
                stack[i] = np.pad(sdf, ((0, h - sdf.shape[0]), (0, w - sdf.shape[1])), mode="edge")
            origins = np.array([r[1] for r in rasters], dtype=np.float64).reshape(-1, 2)
            res = np.array([r[2] for r in rasters], dtype=np.float64)
        else:
            stack, origins, res = np.ones((1, 2, 2)), np.zeros((1, 2)), np.ones(1)
        ids = np.full(batch, -1, dtype=np.int32) if raster_ids is None else np.asarray(raster_ids, dtype=np.int32)
        T, V = model.dtype, model.vec
        return cls(
            wp.array(centers, dtype=V), wp.array(radii, dtype=T), wp.array(counts, dtype=wp.int32),
            wp.array(stack, dtype=T), wp.array(ids, dtype=wp.int32), wp.array(origins, dtype=V),
            wp.array(res, dtype=T),
        )

    @property
    def batch(self) -> int:
        return self.obs_count.shape[0]

    @property
    def n_max(self) -> int:
        return self.obs_center.shape[1]

    @functools.cached_property
    def struct(self):
        """This world as the kernels' ``World`` struct (the same arrays)."""
        return wt.make_struct(wt.WORLD, self)

    @property
    def kernel_args(self) -> dict:
        return {"world": self.struct}
