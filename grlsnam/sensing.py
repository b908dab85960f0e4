"""What the robot senses and the map it builds (sensor policy pi_y's environment, paper D.1, E.5).

The sensor is a square window of half-size h around c + a * heading (a = look-ahead offset).
A circle becomes *known* when it overlaps a window the robot has actually had; a raster cell
becomes known when a window covers it. Known circles live in a ``scipy.spatial.cKDTree``
(rebuilt when the set changes) that serves every neighbour query. The belief raster keeps the
known occupied cells; its SDF (``scipy.ndimage.distance_transform_edt``) is what the navigator's
barrier and clearances use (the true raster only decides collisions).

Sensing noise for the robustness study (paper I.7), all off by default: position jitter sigma,
relative radius error, miss probability per obstacle and query, false positives per query.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from .errors import GrlsnamInputError
from .scene import Occupancy, Scene, grid_sdf

COVERAGE_RESOLUTION = 0.05  # m per cell of the mapping-ratio raster, the same for every method


@dataclass(frozen=True)
class SensingNoise:
    position_sigma: float = 0.0     # m, Gaussian jitter of a detected centre
    radius_error: float = 0.0       # relative, detected r = r (1 + U(-e, e))
    miss_probability: float = 0.0   # per obstacle and query
    false_positive_rate: float = 0.0  # expected spurious circles per query

    def __post_init__(self):
        for name in ("position_sigma", "radius_error", "miss_probability", "false_positive_rate"):
            v = getattr(self, name)
            if not np.isfinite(v) or v < 0:
                raise GrlsnamInputError(f"noise.{name}", v, "must be finite and >= 0")
        if self.miss_probability > 1:
            raise GrlsnamInputError("noise.miss_probability", self.miss_probability, "must be <= 1")

    @classmethod
    def from_level(cls, sigma: float) -> "SensingNoise":
        """A robustness level sigma (Table 6): centre jitter sigma m, radius error sigma, miss
        probability sigma, 2 sigma false positives per query."""
        sigma = float(sigma)
        return cls(position_sigma=sigma, radius_error=sigma, miss_probability=sigma, false_positive_rate=2 * sigma)

    @property
    def active(self) -> bool:
        return any((self.position_sigma, self.radius_error, self.miss_probability, self.false_positive_rate))


def circle_overlaps_window(centers: np.ndarray, radii: np.ndarray, wc: np.ndarray, half: float) -> np.ndarray:
    """Which circles intersect the axis-aligned square (centre wc, half-size half)."""
    d = np.abs(centers - wc) - half
    outside = np.linalg.norm(np.maximum(d, 0.0), axis=1)
    return outside <= radii


class BeliefMap:
    """The robot's map: known circles (with a KD-tree), known raster cells, and window coverage."""

    def __init__(self, scene: Scene, noise: SensingNoise = SensingNoise(), rng: np.random.Generator | None = None):
        self.scene = scene
        self.noise = noise
        self.rng = rng if rng is not None else np.random.default_rng(0)
        self.true_circles = scene.obstacles
        self.known_ids: list[int] = []           # indices into the true circles (or -1 for false positives)
        self.known: np.ndarray = np.zeros((0, 3))  # detected (possibly noisy) circles
        self.tree: cKDTree | None = None
        b = scene.bounds
        w = max(1, int(round((b[2] - b[0]) / COVERAGE_RESOLUTION)))
        h = max(1, int(round((b[3] - b[1]) / COVERAGE_RESOLUTION)))
        self.coverage = np.zeros((h, w), dtype=bool)
        self.raster = scene.occupancy
        if self.raster is not None:
            self.known_cells = np.zeros(self.raster.grid.shape, dtype=bool)  # sensed cells (free or occupied)
            self._raster_sdf = None
        self._sensed_true = np.zeros(len(self.true_circles), dtype=bool)
        self.version = 0  # bumps whenever the known map changes
        self.additions: list[np.ndarray] = []  # (n, 3) circles per change: new circles, or new cells as discs
        self._row_of_true: dict[int, int] = {}
        self._obs_sum = np.zeros((0, 3))
        self._obs_n = np.zeros(0)

    # ------------------------------------------------------------------ sensing
    def _noisy(self, circles: np.ndarray) -> np.ndarray:
        det = circles.copy()
        if self.noise.position_sigma > 0:
            det[:, :2] += self.rng.normal(0, self.noise.position_sigma, (len(det), 2))
        if self.noise.radius_error > 0:
            det[:, 2] *= 1 + self.rng.uniform(-self.noise.radius_error, self.noise.radius_error, len(det))
            det[:, 2] = np.maximum(det[:, 2], 0.02)
        return det

    def sense(self, center: np.ndarray, half: float, robot=None) -> dict:
        """Sense one window; returns ΔE: ``{"circles": (n, 3) new circles, "cells": n_new_cells}``.

        With noise, an obstacle seen again is re-measured and its estimate becomes the running mean
        of its observations (the map refines as the robot keeps looking). ``robot = (centre,
        radius)``: false positives never fall on the robot's own footprint."""
        self._cover(center, half)
        new = np.zeros((0, 3))
        if len(self.true_circles):
            in_view = circle_overlaps_window(self.true_circles[:, :2], self.true_circles[:, 2], center, half)
            if (self.noise.position_sigma > 0 or self.noise.radius_error > 0) and np.any(in_view & self._sensed_true):
                self._refine(np.nonzero(in_view & self._sensed_true)[0])
            hit = in_view & ~self._sensed_true
            idx = np.nonzero(hit)[0]
            if self.noise.miss_probability > 0 and len(idx):
                idx = idx[self.rng.uniform(size=len(idx)) >= self.noise.miss_probability]
            if len(idx):
                det = self._noisy(self.true_circles[idx])
                self._sensed_true[idx] = True
                for i, row in zip(idx, range(len(self.known), len(self.known) + len(idx))):
                    self._row_of_true[int(i)] = row
                self.known_ids += idx.tolist()
                self._obs_sum = np.vstack([self._obs_sum, det])
                self._obs_n = np.concatenate([self._obs_n, np.ones(len(det))])
                new = det
        if self.noise.false_positive_rate > 0:
            k = self.rng.poisson(self.noise.false_positive_rate)
            if k:
                fp = np.column_stack([center + self.rng.uniform(-half, half, (k, 2)), self.rng.uniform(0.05, 0.15, k)])
                if robot is not None:
                    rc, rr = robot
                    fp = fp[np.linalg.norm(fp[:, :2] - np.asarray(rc), axis=1) > rr + fp[:, 2] + 0.05]
                if len(fp):
                    self.known_ids += [-1] * len(fp)
                    self._obs_sum = np.vstack([self._obs_sum, fp])
                    self._obs_n = np.concatenate([self._obs_n, np.ones(len(fp))])
                    new = np.vstack([new, fp])
        if len(new):
            self.known = np.vstack([self.known, new])
            self.tree = cKDTree(self.known[:, :2])
            self.version += 1
            self.additions.append(new.copy())
        cells = 0
        if self.raster is not None:
            cells = self._sense_raster(center, half)
        return {"circles": new, "cells": cells}

    def _refine(self, true_idx: np.ndarray):
        """Re-measure already known obstacles (noise on) and average the observations."""
        if self.noise.miss_probability > 0:
            true_idx = true_idx[self.rng.uniform(size=len(true_idx)) >= self.noise.miss_probability]
        if not len(true_idx):
            return
        rows = np.array([self._row_of_true[int(i)] for i in true_idx])
        self._obs_sum[rows] += self._noisy(self.true_circles[true_idx])
        self._obs_n[rows] += 1
        self.known[rows] = self._obs_sum[rows] / self._obs_n[rows, None]
        self.tree = cKDTree(self.known[:, :2])
        self.version += 1

    def _window_slice(self, occ_origin, res, shape, center, half):
        lo = np.floor((center - half - occ_origin) / res).astype(int)
        hi = np.ceil((center + half - occ_origin) / res).astype(int)
        h, w = shape
        return slice(max(lo[1], 0), min(hi[1], h)), slice(max(lo[0], 0), min(hi[0], w))

    def _cover(self, center, half):
        ys, xs = self._window_slice(self.scene.bounds[:2], COVERAGE_RESOLUTION, self.coverage.shape, center, half)
        self.coverage[ys, xs] = True

    def _sense_raster(self, center, half) -> int:
        occ = self.raster
        ys, xs = self._window_slice(occ.origin, occ.resolution, occ.grid.shape, center, half)
        before = self.known_cells[ys, xs]
        fresh = occ.grid[ys, xs] & ~before
        new_occupied = int(np.sum(fresh))
        self.known_cells[ys, xs] = True
        if new_occupied:
            self._raster_sdf = None
            self.version += 1
            iy, ix = np.nonzero(fresh)
            centres = occ.origin + (np.stack([ix + xs.start, iy + ys.start], 1) + 0.5) * occ.resolution
            self.additions.append(np.column_stack([centres, np.full(len(centres), 0.71 * occ.resolution)]))
        return new_occupied

    # ------------------------------------------------------------------ queries
    @property
    def known_raster(self) -> Occupancy | None:
        """Known occupied cells (unknown counts as free, optimistically)."""
        if self.raster is None:
            return None
        return Occupancy(self.raster.grid & self.known_cells, self.raster.resolution, self.raster.origin)

    def raster_sdf(self) -> np.ndarray | None:
        if self.raster is None:
            return None
        if self._raster_sdf is None:
            self._raster_sdf = grid_sdf(self.raster.grid & self.known_cells, self.raster.resolution)
        return self._raster_sdf

    def near(self, point: np.ndarray, radius: float, limit: int | None = None) -> np.ndarray:
        """Indices of known circles whose surface is within ``radius`` of ``point`` (in index
        order); with more than ``limit`` of them, the ``limit`` nearest by surface distance."""
        if self.tree is None:
            return np.zeros(0, dtype=int)
        rmax = float(self.known[:, 2].max())
        idx = np.asarray(self.tree.query_ball_point(point, radius + rmax), dtype=int)
        if len(idx) == 0:
            return idx
        d = np.linalg.norm(self.known[idx, :2] - point, axis=1) - self.known[idx, 2]
        ids = np.sort(idx[d <= radius])
        if limit is not None and len(ids) > limit:
            d = np.linalg.norm(self.known[ids, :2] - point, axis=1) - self.known[ids, 2]
            ids = ids[np.argsort(d)[:limit]]
        return ids

    def mapping_ratio(self) -> float:
        """Covered area / world area on the 0.05 m coverage raster (area of the union of the
        windows, free space and obstacles alike, clipped to the world bounds)."""
        return float(self.coverage.mean())

    def sensed_true_obstacles(self) -> np.ndarray:
        """Boolean mask over the true circles: which were ever sensed."""
        return self._sensed_true.copy()
