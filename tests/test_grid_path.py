"""Grid shortest paths: optimal on hand-made grids, no corner cutting, a clear 'no path'."""

import numpy as np
import pytest

from grlsnam.world.grid_path import clearance_map, shortest_path
from grlsnam.world.scene import Occupancy

SQ2 = np.sqrt(2.0)


def occ(grid, res=1.0):
    return Occupancy(np.asarray(grid, dtype=bool), res, np.zeros(2))


def test_open_grid_diagonal_and_mixed():
    g = np.zeros((5, 5), bool)
    assert shortest_path(occ(g), (0.5, 0.5), (4.5, 4.5)).length == pytest.approx(4 * SQ2)
    assert shortest_path(occ(g), (0.5, 0.5), (4.5, 2.5)).length == pytest.approx(2 * SQ2 + 2)
    assert shortest_path(occ(g, 0.1), (0.05, 0.05), (0.45, 0.25)).length == pytest.approx((2 * SQ2 + 2) * 0.1)


def test_wall_with_gap_known_length():
    g = np.zeros((5, 5), bool)
    g[:4, 2] = True  # wall in column 2, open only at the top row
    p = shortest_path(occ(g), (0.5, 0.5), (4.5, 0.5))
    # optimum: one diagonal and three up, two across the gap (no corner cutting at the wall top),
    # one diagonal and three down
    assert p.length == pytest.approx(8 + 2 * SQ2)
    assert all(not g[iy, ix] for ix, iy in p.cells)


def test_no_corner_cutting():
    g = np.zeros((2, 2), bool)
    g[0, 1] = g[1, 0] = True
    assert shortest_path(occ(g), (0.5, 0.5), (1.5, 1.5)) is None


def test_no_path_is_none_not_a_fake_path():
    g = np.zeros((3, 5), bool)
    g[:, 2] = True
    assert shortest_path(occ(g), (0.5, 0.5), (4.5, 0.5)) is None
    assert shortest_path(occ(g), (2.5, 0.5), (4.5, 0.5)) is None  # start blocked


def test_clearance_map_counts_walls():
    g = np.zeros((9, 9), bool)
    c = clearance_map(occ(g, 0.1))
    assert c[4, 4] == pytest.approx(0.45)  # 5 cells to the border wall, minus half a cell
    assert c[0, 0] == pytest.approx(0.05)


def test_cached_graph_equals_explicit_graph():
    from scipy.sparse.csgraph import dijkstra

    from grlsnam.world.grid_path import BLOCKED, grid_graph, grid_graph_fast

    rng = np.random.default_rng(0)
    free = rng.uniform(size=(23, 31)) > 0.3
    free[0, 0] = free[0, 1] = free[1, 0] = free[1, 1] = True
    cost = 1.0 + rng.uniform(size=free.shape)
    d1 = dijkstra(grid_graph(free, cost), directed=False, indices=0)
    d2 = dijkstra(grid_graph_fast(free, cost), directed=False, indices=0, limit=0.5 * BLOCKED)
    assert np.isfinite(d1).sum() > 100
    assert np.allclose(np.where(np.isfinite(d1), d1, -1), np.where(np.isfinite(d2), d2, -1))
