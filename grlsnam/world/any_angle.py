"""Any-angle shortest feasible paths: the SPL reference l (Anderson et al. 2018) without a grid's bias.

For a disc of radius ρ among circles, the shortest collision-free path of its centre is a taut
string: straight segments tangent to the circles inflated by ρ, joined by arcs along them. We
compute it on a *reduced visibility graph* (Lozano-Pérez & Wesley 1979): every inflated circle is
replaced by its circumscribed regular n-gon (so the polygon contains the circle and every path on
the graph is feasible; its arcs are at most 1/cos(π/n) − 1 = 0.12 % long at n = 64), vertices inside
another inflated circle or outside the bounds shrunk by ρ are dropped, an edge joins two vertices
(or the start, the goal) when the segment clears every inflated circle and is tangent at both ends
(it does not enter the polygon it leaves), and SciPy's Dijkstra finds the shortest path. A feasible
straight line is its own shortest path, so it scores SPL 1.

Scenes with an occupancy raster (dungeon maps) have no circle list to inflate: there the 8-connected
grid path (:func:`grlsnam.world.grid_path.feasible_path`) is pulled taut by greedy line-of-sight
shortcuts against the true clearance (within half a cell, the grid's own accuracy), which removes
the grid's zig-zag but keeps its homotopy class; there l is exact to the grid's accuracy only (a
greedy shortcut may leave a few per cent, the half-cell tolerance may cut a corner by as much).
The same taut grid path is the reference of a circle world whose only passage is narrower than the
disc by less than the grid's half cell (the generators accept scenes by the grid check).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import dijkstra

from .grid_path import feasible_path, segment_clear
from .scene import Scene

POLYGON_SIDES = 64
TOUCH = 1e-9          # m: a segment may touch an inflated circle (a polygon edge is tangent to it)
CHUNK = 256           # source vertices per block of the visibility test (bounds the memory)


@dataclass
class AnyAnglePath:
    length: float          # metres
    points: np.ndarray     # (M, 2) vertices from start to goal
    exact: bool = True     # False: the taut grid path (feasible within half a grid cell)


def _segment_clearance(p: np.ndarray, q: np.ndarray, centres: np.ndarray) -> np.ndarray:
    """Distance from each circle centre (C, 2) to every segment p[k]-q[k] (K, 2): (K, C)."""
    d = q - p
    dd = np.maximum(np.einsum("ij,ij->i", d, d), 1e-300)
    w = centres[None, :, :] - p[:, None, :]
    t = np.clip(np.einsum("kcj,kj->kc", w, d) / dd[:, None], 0.0, 1.0)
    foot = p[:, None, :] + t[..., None] * d[:, None, :]
    return np.linalg.norm(centres[None, :, :] - foot, axis=-1)


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]


def _polygon_vertices(circles: np.ndarray, radius: float, n: int):
    """Vertices of each inflated circle's circumscribed n-gon and their two neighbours on it; those
    inside another inflated circle are dropped later."""
    ang = 2.0 * np.pi * np.arange(n) / n
    ring = np.stack([np.cos(ang), np.sin(ang)], 1) / np.cos(np.pi / n)
    rad = circles[:, 2] + radius
    verts = circles[:, None, :2] + rad[:, None, None] * ring[None]          # (C, n, 2)
    prev = np.roll(verts, 1, axis=1)
    nxt = np.roll(verts, -1, axis=1)
    return verts.reshape(-1, 2), prev.reshape(-1, 2), nxt.reshape(-1, 2)


def _tangent(a: np.ndarray, b: np.ndarray, prev: np.ndarray, nxt: np.ndarray) -> np.ndarray:
    """True where the line a->b leaves the polygon at a: both neighbours of a on one side (or on it)."""
    d = b - a
    s1, s2 = _cross(d, prev - a), _cross(d, nxt - a)
    return s1 * s2 >= -1e-12


def circle_world_path(circles: np.ndarray, bounds: np.ndarray, start, goal, radius: float,
                      n: int = POLYGON_SIDES) -> AnyAnglePath | None:
    """Shortest path of a disc of ``radius`` from ``start`` to ``goal`` among ``circles`` (C, 3)
    inside ``bounds`` (x0, y0, x1, y1) as walls; None when there is none (or an end is blocked)."""
    circles = np.asarray(circles, dtype=np.float64).reshape(-1, 3)
    a, b = np.asarray(start, np.float64), np.asarray(goal, np.float64)
    lo, hi = np.asarray(bounds[:2], np.float64) + radius, np.asarray(bounds[2:], np.float64) - radius
    centres, rad = circles[:, :2], circles[:, 2] + radius

    def inside_box(p):
        return np.all((p >= lo - TOUCH) & (p <= hi + TOUCH), axis=-1)

    def free_point(p):
        return inside_box(p) & np.all(np.linalg.norm(p[..., None, :] - centres, axis=-1) >= rad - TOUCH, axis=-1)

    if not (free_point(a[None])[0] and free_point(b[None])[0]):
        return None
    if len(circles) == 0 or np.all(_segment_clearance(a[None], b[None], centres) >= rad - TOUCH):
        return AnyAnglePath(float(np.linalg.norm(b - a)), np.stack([a, b]))
    verts, prev, nxt = _polygon_vertices(circles, radius, n)
    keep = free_point(verts)
    verts, prev, nxt = verts[keep], prev[keep], nxt[keep]
    # nodes: 0 start, 1 goal, then the polygon vertices (an end point is its own "polygon")
    nodes = np.vstack([a, b, verts])
    prev_all = np.vstack([a, b, prev])
    nxt_all = np.vstack([a, b, nxt])
    is_vertex = np.r_[False, False, np.ones(len(verts), bool)]
    m = len(nodes)
    rows, cols, vals = [], [], []
    for i0 in range(0, m, CHUNK):
        i = np.arange(i0, min(m, i0 + CHUNK))
        ii, jj = np.meshgrid(i, np.arange(m), indexing="ij")
        sel = jj > ii                                   # each undirected edge once
        ii, jj = ii[sel], jj[sel]
        pa, pb = nodes[ii], nodes[jj]
        ok = np.ones(len(ii), bool)
        va, vb = is_vertex[ii], is_vertex[jj]
        ok[va] &= _tangent(pa[va], pb[va], prev_all[ii[va]], nxt_all[ii[va]])
        ok[vb] &= _tangent(pb[vb], pa[vb], prev_all[jj[vb]], nxt_all[jj[vb]])
        ii, jj, pa, pb = ii[ok], jj[ok], pa[ok], pb[ok]
        if not len(ii):
            continue
        free = np.all(_segment_clearance(pa, pb, centres) >= rad[None, :] - TOUCH, axis=1)
        rows.append(ii[free])
        cols.append(jj[free])
        vals.append(np.linalg.norm(pb[free] - pa[free], axis=1))
    if not rows:
        return None
    rows, cols, vals = np.concatenate(rows), np.concatenate(cols), np.concatenate(vals)
    graph = coo_matrix((np.maximum(vals, 1e-15), (rows, cols)), shape=(m, m)).tocsr()
    dist, pred = dijkstra(graph, directed=False, indices=0, return_predecessors=True)
    if not np.isfinite(dist[1]):
        return None
    chain = [1]
    while chain[-1] != 0:
        chain.append(int(pred[chain[-1]]))
    pts = nodes[np.array(chain[::-1])]
    return AnyAnglePath(float(dist[1]), pts)


def pull_taut(scene: Scene, points: np.ndarray, radius: float) -> AnyAnglePath:
    """Line-of-sight shortcuts of a feasible polyline against the scene's true clearance: from each
    kept vertex, go on to later vertices while the disc of ``radius`` reaches them in a straight
    line, and keep the last one it reaches."""
    pts = np.asarray(points, dtype=np.float64)
    out, i = [pts[0]], 0
    while i < len(pts) - 1:
        j = i + 1
        while j + 1 < len(pts) and segment_clear(scene, pts[i], pts[j + 1], radius):
            j += 1
        out.append(pts[j])
        i = j
    out = np.array(out)
    return AnyAnglePath(float(np.sum(np.linalg.norm(np.diff(out, axis=0), axis=1))), out, exact=False)


def shortest_feasible_path(scene: Scene, radius: float, resolution: float = 0.05) -> AnyAnglePath | None:
    """The shortest path of a disc of ``radius`` from the scene's start to its goal on the true map:
    exact up to the polygon's 0.12 % on circle worlds, the taut grid path on raster worlds. Where
    only the grid finds a path (a gap narrower than 2 ``radius`` by less than the grid's half-cell
    accuracy: the scene generators accept scenes by that grid check) it is the taut grid path too,
    so that every generated scene has its reference."""
    if scene.occupancy is None:
        path = circle_world_path(scene.obstacles, scene.bounds, scene.start, scene.goal, radius)
        if path is not None:
            return path
    grid = feasible_path(scene, radius, resolution)
    if grid is None:
        return None
    pts = np.vstack([scene.start, grid.points[1:-1], scene.goal]) if len(grid.points) > 2 else np.stack([scene.start, scene.goal])
    # the grid keeps cell centres at clearance >= radius; a segment between them is held to the
    # same rule within half a cell (the raster's own accuracy)
    return pull_taut(scene, pts, radius - 0.5 * resolution)


def reference_length(scene: Scene) -> float | None:
    """l of SPL: the shortest feasible path length of the ring at its minimum scale on the true map;
    None when there is none."""
    path = shortest_feasible_path(scene, scene.robot.r_min)
    return None if path is None else path.length
