"""What the robot senses and the map it builds (sensor policy pi_y's environment, paper D.1, E.5).

The sensor is a square window of half-size h around c + a * heading (a = look-ahead offset).
A circle becomes *known* when it overlaps a window the robot has actually had; a raster cell
becomes known when a window covers it. Known circles live in a ``scipy.spatial.cKDTree``
(rebuilt when the set changes) that serves every neighbour query. The belief raster keeps the
known occupied cells; its SDF (``scipy.ndimage.distance_transform_edt``) is what the navigator's
barrier and clearances use (the true raster only decides collisions).

Sensing noise for the robustness study (paper I.7), all off by default: position jitter sigma,
relative radius error, miss probability per obstacle and query, false positives per query.
A noisy map is kept as a robot would keep it (``MapUncertainty``; every rule is a no-op without
noise): an estimate grows by its standard error, the robot's own body is known free space, and a
circle looked at again and again without being seen is retracted.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from ..errors import GrlsnamInputError, require_ints, require_numbers
from ..world.scene import Occupancy, Scene, grid_sdf

COVERAGE_RESOLUTION = 0.05  # m per cell of the mapping-ratio raster, the same for every method


@dataclass(frozen=True)
class SensingNoise:
    position_sigma: float = 0.0     # m, Gaussian jitter of a detected centre
    radius_error: float = 0.0       # relative, detected r = r (1 + U(-e, e))
    miss_probability: float = 0.0   # per obstacle and query
    false_positive_rate: float = 0.0  # expected spurious circles per query

    def __post_init__(self):
        require_numbers(self, "noise", ("position_sigma", "radius_error", "miss_probability", "false_positive_rate"))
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


NEVER = 10**9   # retract_after of a map that never retracts


@dataclass(frozen=True)
class MapUncertainty:
    """How the belief map treats noisy detections (the robustness levels, paper I.7). With
    ``SensingNoise()`` every rule is inactive and the map is the plain union of detections.

    - ``inflation`` kappa: a circle's estimate is the mean of its n observations with its radius
      grown by kappa times the mean's standard error, sqrt(sigma^2 + (e r)^2 / 3) / sqrt(n)
      (centre jitter sigma, uniform relative radius error e);
    - ``free_margin``: the robot's body is free space (it is not in collision), so an estimate keeps
      at least ``free_margin * sigma`` from the ring's boundary, and a detection whose centre falls
      inside the body is dropped (it is sensed again at the next query);
    - ``retract_after``: a circle whose estimated centre lies well inside the window (by three
      standard errors) and which is not detected at this many such looks in a row is retracted (a
      false positive; a true circle is retracted by a run of k looks with probability miss^k) —
      and restored if it is seen again. A circle that leaves the map makes the stage manager
      re-plan (``removals``).
    """
    inflation: float = 0.0
    free_margin: float = 0.5
    retract_after: int = 3

    def __post_init__(self):
        require_numbers(self, "mapping", ("inflation", "free_margin"))
        require_ints(self, "mapping", ("retract_after",))

    @classmethod
    def off(cls) -> "MapUncertainty":
        """Detections at face value (the ablation): no inflation, no body rule, no retraction; the
        map of the previous releases, draw for draw."""
        return cls(inflation=0.0, free_margin=0.0, retract_after=NEVER)

    @property
    def retracts(self) -> bool:
        return self.retract_after < NEVER


def _polygon_distance(points: np.ndarray, poly: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Distance of points (M, 2) to the closed polygon poly (K, 2) and whether each is inside."""
    a, b = poly, np.roll(poly, -1, axis=0)
    ab = b - a
    ap = points[:, None, :] - a[None]
    t = np.clip(np.einsum("mkd,kd->mk", ap, ab) / np.maximum(np.einsum("kd,kd->k", ab, ab), 1e-18), 0.0, 1.0)
    dist = np.linalg.norm(ap - t[..., None] * ab[None], axis=2).min(axis=1)
    # even-odd rule: edges that straddle the point's horizontal line, crossed to its right
    y, x = points[:, 1:2], points[:, 0:1]
    straddle = (a[None, :, 1] > y) != (b[None, :, 1] > y)
    with np.errstate(divide="ignore", invalid="ignore"):
        xc = a[None, :, 0] + (y - a[None, :, 1]) * ab[None, :, 0] / ab[None, :, 1]
    inside = (np.sum(straddle & (x < xc), axis=1) % 2) == 1
    return dist, inside


def circle_overlaps_window(centers: np.ndarray, radii: np.ndarray, wc: np.ndarray, half: float) -> np.ndarray:
    """Which circles intersect the axis-aligned square (centre wc, half-size half)."""
    d = np.abs(centers - wc) - half
    outside = np.linalg.norm(np.maximum(d, 0.0), axis=1)
    return outside <= radii


class BeliefMap:
    """The robot's map: known circles (with a KD-tree), known raster cells, and window coverage."""

    def __init__(self, scene: Scene, noise: SensingNoise = SensingNoise(), rng: np.random.Generator | None = None,
                 mapping: MapUncertainty = MapUncertainty()):
        self.scene = scene
        self.noise = noise
        self.mapping = mapping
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
        self.removals = 0   # how many times circles left the map (noise only: retracted, or inside the body)
        self._row_of_true: dict[int, int] = {}
        self._obs_sum = np.zeros((0, 3))
        self._obs_n = np.zeros(0)
        self._unseen = np.zeros(0, dtype=np.int64)   # queries in a row a circle was looked at, not seen
        self.retracted = np.zeros(0, dtype=bool)      # rows taken back as false positives
        self.in_body = np.zeros(0, dtype=bool)        # rows with no room off the robot's body this query
        self._body = None                              # the robot's boundary (K, 2) at this query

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
        of its observations (the map refines as the robot keeps looking), kept by the rules of
        :class:`MapUncertainty`. ``robot = (centre, radius[, boundary (K, 2)])``: false positives
        never fall on the robot's disc, and estimates keep clear of its boundary (the disc if none)."""
        self._cover(center, half)
        self._body = None
        if robot is not None and self.noise.active:
            if len(robot) > 2:
                self._body = np.asarray(robot[2], dtype=np.float64)
            else:   # the robot's disc as a 64-gon
                a = np.linspace(0, 2 * np.pi, 64, endpoint=False)
                self._body = np.asarray(robot[0]) + robot[1] * np.stack([np.cos(a), np.sin(a)], 1)
        new = np.zeros((0, 3))
        seen_rows = np.zeros(0, dtype=np.int64)
        changed = False
        if len(self.true_circles):
            in_view = circle_overlaps_window(self.true_circles[:, :2], self.true_circles[:, 2], center, half)
            if self.remeasures and np.any(in_view & self._sensed_true):
                seen_rows = self._refine(np.nonzero(in_view & self._sensed_true)[0])
                changed = len(seen_rows) > 0
            elif self.noise.active and self.mapping.retracts:   # which known circles this query sees
                seen_rows = self._detected(np.nonzero(in_view & self._sensed_true)[0])
            hit = in_view & ~self._sensed_true
            idx = np.nonzero(hit)[0]
            if self.noise.miss_probability > 0 and len(idx):
                idx = idx[self.rng.uniform(size=len(idx)) >= self.noise.miss_probability]
            if len(idx):
                det = self._noisy(self.true_circles[idx])
                keep = self._outside_body(det[:, :2])
                idx, det = idx[keep], det[keep]
            if len(idx):
                self._sensed_true[idx] = True
                for i, row in zip(idx, range(len(self.known), len(self.known) + len(idx))):
                    self._row_of_true[int(i)] = row
                self.known_ids += idx.tolist()
                new = self._append(det)
        if self.noise.false_positive_rate > 0:
            k = self.rng.poisson(self.noise.false_positive_rate)
            if k:
                fp = np.column_stack([center + self.rng.uniform(-half, half, (k, 2)), self.rng.uniform(0.05, 0.15, k)])
                if robot is not None:
                    rc, rr = robot[0], robot[1]
                    fp = fp[np.linalg.norm(fp[:, :2] - np.asarray(rc), axis=1) > rr + fp[:, 2] + 0.05]
                if len(fp):
                    self.known_ids += [-1] * len(fp)
                    new = np.vstack([new, self._append(fp)])
        moved = np.zeros((0, 3))   # circles that re-entered the map or changed: the planner checks them
        if self.noise.active and len(self.known):
            gone_before = self.suppressed
            flipped = self._retract_unseen(center, half, seen_rows, n_old=len(self.known) - len(new))
            flipped = np.union1d(flipped, self._reestimate_all())
            if len(flipped):
                changed = True
                left = self.suppressed[flipped] & ~gone_before[flipped]
                self.removals += int(left.any())   # a circle left the map: any plan may now be beaten
                moved = self.known[flipped[~left]]
        if len(new) or changed:
            self.tree = cKDTree(self.known[:, :2])
            self.version += 1
        if len(new) or len(moved):
            self.additions.append(np.vstack([new, moved]))
        cells = 0
        if self.raster is not None:
            cells = self._sense_raster(center, half)
        return {"circles": new, "cells": cells}

    # ------------------------------------------------------------------ the estimates (MapUncertainty)
    def _append(self, det: np.ndarray) -> np.ndarray:
        """New rows: their first observation; returns their estimates."""
        rows = np.arange(len(self.known), len(self.known) + len(det))
        self._obs_sum = np.vstack([self._obs_sum, det])
        self._obs_n = np.concatenate([self._obs_n, np.ones(len(det))])
        self._unseen = np.concatenate([self._unseen, np.zeros(len(det), dtype=np.int64)])
        self.retracted = np.concatenate([self.retracted, np.zeros(len(det), dtype=bool)])
        self.in_body = np.concatenate([self.in_body, np.zeros(len(det), dtype=bool)])
        self.known = np.vstack([self.known, np.zeros((len(det), 3))])
        self._estimate(rows)
        return self.known[rows].copy()

    def _standard_error(self, rows: np.ndarray) -> np.ndarray:
        """The standard error (m) of the rows' mean centre and radius along a normal."""
        mean_r = self._obs_sum[rows, 2] / self._obs_n[rows]
        one = np.sqrt(self.noise.position_sigma ** 2 + (self.noise.radius_error * mean_r) ** 2 / 3.0)
        return one / np.sqrt(self._obs_n[rows])

    def _estimate(self, rows: np.ndarray):
        """The rows' estimates: the mean observation, grown by kappa standard errors, clipped to keep
        ``free_margin * sigma`` off the robot's body (a row with less than 2 cm of room there, or
        whose centre is inside the body, is left out of the map for this query: ``in_body``)."""
        est = self._obs_sum[rows] / self._obs_n[rows, None]
        hidden = np.zeros(len(rows), dtype=bool)
        if self.noise.active:
            est[:, 2] += self.mapping.inflation * self._standard_error(rows)
            if self._body is not None and self.mapping.free_margin > 0:
                dist, inside = _polygon_distance(est[:, :2], self._body)
                room = np.where(inside, 0.0, dist) - self.mapping.free_margin * self.noise.position_sigma
                hidden = room < 0.02
                est[:, 2] = np.where(hidden, est[:, 2], np.minimum(est[:, 2], room))
        self.known[rows] = est
        self.in_body[rows] = hidden

    def _reestimate_all(self) -> np.ndarray:
        """Every row against this query's body (a row clipped or hidden before is freed when the ring
        has moved on); the rows whose estimate or visibility changed."""
        rows = np.arange(len(self.known))
        before, hidden_before = self.known.copy(), self.in_body.copy()
        self._estimate(rows)
        return rows[np.any(self.known != before, axis=1) | (self.in_body != hidden_before)]

    @property
    def suppressed(self) -> np.ndarray:
        """Rows out of the map now: retracted, or with no room off the robot's body."""
        return self.retracted | self.in_body

    def _outside_body(self, centres: np.ndarray) -> np.ndarray:
        """Which detected centres lie outside the robot's body (all without a body or the rule)."""
        if self._body is None or self.mapping.free_margin <= 0 or not len(centres):
            return np.ones(len(centres), dtype=bool)
        return ~_polygon_distance(centres, self._body)[1]

    def _detected(self, true_idx: np.ndarray) -> np.ndarray:
        """Known true circles in view that this query detects (misses drawn); their rows."""
        if self.noise.miss_probability > 0 and len(true_idx):
            true_idx = true_idx[self.rng.uniform(size=len(true_idx)) >= self.noise.miss_probability]
        return np.array([self._row_of_true[int(i)] for i in true_idx], dtype=np.int64)

    def _retract_unseen(self, center, half, seen_rows, n_old: int) -> np.ndarray:
        """Count, for the rows known before this query, a look without a detection; retract a row
        after ``retract_after`` of them in a row, restore a retracted one that is seen again; the
        rows that changed state."""
        rows = np.arange(n_old)
        se = self._standard_error(rows)
        looked = np.all(np.abs(self.known[rows, :2] - center) <= half - 3.0 * se[:, None], axis=1)
        seen = np.zeros(n_old, dtype=bool)
        seen[seen_rows] = True
        self._unseen[rows[seen]] = 0
        self._unseen[rows[looked & ~seen]] += 1
        before = self.retracted[:n_old].copy()
        self.retracted[:n_old] = (self.retracted[:n_old] & ~seen) | (self._unseen[:n_old] >= self.mapping.retract_after)
        return rows[before != self.retracted[:n_old]]

    def _refine(self, true_idx: np.ndarray) -> np.ndarray:
        """Re-measure already known obstacles (noise on) and average the observations; the rows seen."""
        rows = self._detected(true_idx)
        if not len(rows):
            return rows
        self._obs_sum[rows] += self._noisy(self.true_circles[np.asarray(self.known_ids)[rows]])
        self._obs_n[rows] += 1
        self._estimate(rows)
        return rows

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

    @property
    def remeasures(self) -> bool:
        """Whether every look re-measures the known circles in view (centre or radius noise)."""
        return self.noise.position_sigma > 0 or self.noise.radius_error > 0

    def seen_once(self) -> np.ndarray | None:
        """Which known rows rest on one detection (a false positive is never detected again, a true
        circle in view is re-measured at every look it is not missed); None when looks do not
        re-measure, so that a count tells nothing."""
        return self._obs_n < 2 if self.remeasures else None

    def map_circles(self) -> np.ndarray:
        """The known circles as the planners see them: a suppressed row has radius 0 (rows keep
        their index, which the navigator's alpha table is keyed by)."""
        gone = self.suppressed
        if not gone.any():
            return self.known
        out = self.known.copy()
        out[gone, 2] = 0.0
        return out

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
        ids = np.sort(idx[(d <= radius) & ~self.suppressed[idx]])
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
