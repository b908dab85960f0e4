"""Shortest paths on occupancy grids (8-connected, no corner cutting), via SciPy's Dijkstra.

Shared by the scene generators (solvability checks), the A* baselines and the any-angle SPL
reference (:mod:`grlsnam.world.any_angle`, which pulls a raster world's grid path taut).
A diagonal move is allowed only when both orthogonally adjacent cells are free, so a path
never squeezes between two blocked cells that touch at a corner. "No path" is a ``None``
result, never a fake one-point path.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import ndimage
import functools

from scipy.sparse import coo_matrix, csr_matrix
from scipy.sparse.csgraph import dijkstra

from .scene import Occupancy, Scene

SQRT2 = float(np.sqrt(2.0))


@dataclass
class GridPath:
    length: float               # metres
    cells: np.ndarray           # (M, 2) integer (ix, iy)
    points: np.ndarray          # (M, 2) world coordinates of the cell centres


def clearance_map(occ: Occupancy, bounds_are_walls: bool = True) -> np.ndarray:
    """Distance (m) from each cell centre to the nearest obstacle cell's boundary (0 inside obstacles).

    With ``bounds_are_walls`` the grid border counts as an obstacle.
    """
    grid = occ.grid
    if bounds_are_walls:
        grid = np.pad(grid, 1, constant_values=True)
    if not grid.any():
        return np.full(occ.grid.shape, np.inf)
    d = ndimage.distance_transform_edt(~grid) * occ.resolution - 0.5 * occ.resolution
    d = np.maximum(d, 0.0)
    d[grid] = 0.0
    return d[1:-1, 1:-1] if bounds_are_walls else d


DIRECTIONS = ((0, 1), (1, 0), (1, 1), (1, -1))  # dy >= 0: each undirected edge once


def _direction_slices(h: int, w: int, dy: int, dx: int):
    """Row and column slices of the two cells (a, b) of every edge of direction (dy, dx)."""
    ys, y2 = slice(0, h - dy), slice(dy, h)
    xa, xb = (slice(0, w - dx), slice(dx, w)) if dx >= 0 else (slice(-dx, w), slice(0, w + dx))
    return ys, y2, xa, xb


def grid_graph(free: np.ndarray, cost: np.ndarray | None = None):
    """Sparse 8-connected graph of free cells, each undirected edge stored once (use it with
    ``directed=False``). Edge weight = step length (cells) times the mean of the two cells'
    ``cost`` (1 where cost is None)."""
    h, w = free.shape
    idx = np.arange(h * w).reshape(h, w)
    rows, cols, vals = [], [], []
    c = np.ones((h, w)) if cost is None else cost
    for dy, dx in DIRECTIONS:
        ys, y2, xa, xb = _direction_slices(h, w, dy, dx)
        ok = free[ys, xa] & free[y2, xb]
        if dx != 0 and dy != 0:  # no corner cutting
            ok &= free[ys, xb] & free[y2, xa]
        step = SQRT2 if (dx and dy) else 1.0
        a = idx[ys, xa][ok]
        b = idx[y2, xb][ok]
        wgt = step * 0.5 * (c[ys, xa][ok] + c[y2, xb][ok])
        rows.append(a)
        cols.append(b)
        vals.append(wgt)
    rows = np.concatenate(rows)
    cols = np.concatenate(cols)
    vals = np.concatenate(vals)
    return coo_matrix((vals, (rows, cols)), shape=(h * w, h * w)).tocsr()


BLOCKED = 1e12  # weight of an edge that touches a blocked cell (never relaxed below it)


@functools.lru_cache(maxsize=16)
def _grid_layout(h: int, w: int):
    """Every candidate 8-connected edge of an h x w grid once: the permutation from the
    direction-major order (the four directions' edges one after another, row-major within each)
    into CSR order, with the CSR column indices and row pointers."""
    idx = np.arange(h * w).reshape(h, w)
    a, b = [], []
    for dy, dx in DIRECTIONS:
        ys, y2, xa, xb = _direction_slices(h, w, dy, dx)
        a.append(idx[ys, xa].ravel())
        b.append(idx[y2, xb].ravel())
    a, b = np.concatenate(a), np.concatenate(b)
    order = np.lexsort((b, a))
    indptr = np.searchsorted(a[order], np.arange(h * w + 1)).astype(np.int32)
    return order, b[order].astype(np.int32), indptr


def grid_graph_fast(free: np.ndarray, cost: np.ndarray | None = None):
    """The same graph as :func:`grid_graph` on a cached CSR structure: edges touching a blocked
    cell get the weight BLOCKED instead of being removed. The weights are computed on whole
    slices per direction and put into CSR order by one cached permutation (no per-call sparse
    conversion, no per-edge gathers)."""
    h, w = free.shape
    order, cols, indptr = _grid_layout(h, w)
    c = np.ones((h, w)) if cost is None else np.asarray(cost, dtype=np.float64)
    parts = []
    for dy, dx in DIRECTIONS:
        ys, y2, xa, xb = _direction_slices(h, w, dy, dx)
        ok = free[ys, xa] & free[y2, xb]
        if dx and dy:  # no corner cutting
            ok &= free[ys, xb] & free[y2, xa]
        wgt = (c[ys, xa] + c[y2, xb]) * (0.5 * SQRT2 if (dx and dy) else 0.5)
        wgt[~ok] = BLOCKED
        parts.append(wgt.ravel())
    return csr_matrix((np.concatenate(parts)[order], cols, indptr), shape=(h * w, h * w))


def world_to_cell(occ: Occupancy, p) -> tuple[int, int]:
    ix, iy = np.floor((np.asarray(p, dtype=np.float64) - occ.origin) / occ.resolution).astype(int)
    h, w = occ.grid.shape
    return int(np.clip(ix, 0, w - 1)), int(np.clip(iy, 0, h - 1))


def shortest_path(occ: Occupancy, start, goal, free: np.ndarray | None = None,
                  cost: np.ndarray | None = None) -> GridPath | None:
    """Shortest 8-connected path between the cells of two world points, or None if there is none.

    ``free`` defaults to the unoccupied cells; ``cost`` (per cell, >= 1) multiplies edge lengths.
    The returned length is the path's geometric length in metres (not its cost).
    """
    free = ~occ.grid if free is None else free
    s = world_to_cell(occ, start)
    g = world_to_cell(occ, goal)
    if not (free[s[1], s[0]] and free[g[1], g[0]]):
        return None
    h, w = free.shape
    graph = grid_graph_fast(free, cost)
    si, gi = s[1] * w + s[0], g[1] * w + g[0]
    # explore only up to a generous multiple of the straight-line cost first (most plans end
    # there); if the goal lies beyond it, search the whole grid
    bound = 4.0 * float(np.hypot(s[0] - g[0], s[1] - g[1])) * (1.0 if cost is None else float(np.median(cost))) + 50.0
    bound = min(bound, 0.5 * BLOCKED)
    dist, pred = dijkstra(graph, directed=False, indices=si, return_predecessors=True, limit=bound)
    if not np.isfinite(dist[gi]):
        dist, pred = dijkstra(graph, directed=False, indices=si, return_predecessors=True, limit=0.5 * BLOCKED)
    if not np.isfinite(dist[gi]):
        return None
    chain = [gi]
    while chain[-1] != si:
        chain.append(pred[chain[-1]])
    chain = np.array(chain[::-1])
    cells = np.stack([chain % w, chain // w], axis=1)
    steps = np.abs(np.diff(cells, axis=0)).sum(axis=1)
    length = float(np.sum(np.where(steps == 2, SQRT2, 1.0)) * occ.resolution)
    points = occ.origin + (cells + 0.5) * occ.resolution
    return GridPath(length, cells, points)


def feasible_path(scene: Scene, radius: float, resolution: float = 0.05) -> GridPath | None:
    """Shortest path for a disc of ``radius`` on the true map (cells with clearance >= radius)."""
    occ = scene.occupancy_grid(resolution)
    free = clearance_map(occ) >= radius
    return shortest_path(occ, scene.start, scene.goal, free=free)


def grid_reference_length(scene: Scene, resolution: float = 0.05) -> float | None:
    """The SPL reference before the any-angle one (:func:`grlsnam.world.any_angle.reference_length`):
    the 8-connected grid path of the ring at its minimum scale; None when there is none. Only the
    deep-RL training curves still use it, so that the shipped agents' records reproduce."""
    path = feasible_path(scene, scene.robot.r_min, resolution)
    return None if path is None else path.length


def segment_clear(scene: Scene, a, b, radius: float, step: float = 0.02) -> bool:
    """True when a disc of ``radius`` swept along the segment a-b touches no true obstacle or wall."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    n = max(2, int(np.ceil(np.linalg.norm(b - a) / step)) + 1)
    pts = a + np.linspace(0, 1, n)[:, None] * (b - a)
    return bool(np.all(scene.clearance(pts) >= radius))
