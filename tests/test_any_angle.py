"""The any-angle SPL reference: known answers, feasibility of every returned path, never longer
than the grid path, None where no path exists."""

import dataclasses
import math

import numpy as np
import pytest

from grlsnam.demo import doorway_scene
from grlsnam.world.any_angle import POLYGON_SIDES, circle_world_path, reference_length, shortest_feasible_path
from grlsnam.world.families import family_scenes
from grlsnam.world.grid_path import feasible_path, grid_reference_length
from grlsnam.world.scene import Occupancy, Scene


def _path_clear(scene, points, radius, step=0.004):
    """Every point of the polyline (sampled every ``step`` m) keeps ``radius`` from the true map."""
    pts = [points[0]]
    for a, b in zip(points[:-1], points[1:]):
        n = max(2, int(np.ceil(np.linalg.norm(b - a) / step)) + 1)
        pts.append(a + np.linspace(0, 1, n)[:, None] * (b - a))
    return float(np.min(scene.clearance(np.vstack(pts)))) >= radius - 1e-7


def test_free_straight_line_is_its_own_reference():
    scene = Scene("open", [0, 0, 6, 3], [0.52, 1.37], [5.31, 1.94], np.zeros((0, 3)))
    assert reference_length(scene) == pytest.approx(np.linalg.norm(scene.goal - scene.start), abs=1e-12)


def test_one_circle_known_answer():
    # start and goal symmetric about a circle: two tangents and the arc between their feet
    R, rho, a = 0.6, 0.175, 2.0
    scene = Scene("disc", [-3, -2, 3, 2], [-a, 0.0], [a, 0.0], np.array([[0.0, 0.0, R]]))
    rr = R + rho
    exact = 2 * math.sqrt(a * a - rr * rr) + rr * (math.pi - 2 * math.acos(rr / a))
    got = shortest_feasible_path(scene, rho)
    # the circumscribed polygon is feasible and at most 1/cos(pi/n) - 1 longer on the arc
    assert exact <= got.length <= exact + rr * math.pi * (1 / math.cos(math.pi / POLYGON_SIDES) - 1) + 1e-9
    assert _path_clear(scene, got.points, rho)


def test_blocked_world_has_no_path_and_a_blocked_end_neither():
    wall = np.array([[2.0, y, 0.25] for y in np.arange(-0.2, 3.3, 0.4)])
    scene = Scene("wall", [0, 0, 4, 3], [0.5, 1.5], [3.5, 1.5], wall)
    assert circle_world_path(scene.obstacles, scene.bounds, scene.start, scene.goal, 0.1) is None
    # the goal is free of the circle but too close to it for a disc of this radius
    near = np.array([[2.0, 1.5, 0.5]])
    assert circle_world_path(near, [0, 0, 4, 3], [0.5, 1.5], [2.6, 1.5], 0.2) is None


def _blocked_doorway():
    """The doorway room with start and goal low, so that the straight line hits the wall's posts."""
    base = doorway_scene(gap=0.5)
    return dataclasses.replace(base, start=np.array([0.7, 0.5]), goal=np.array([3.7, 0.5]))


def test_doorway_path_squeezes_through_the_gap():
    scene = _blocked_doorway()
    r = scene.robot.r_min
    straight = float(np.linalg.norm(scene.goal - scene.start))
    assert min(scene.clearance(scene.start + np.linspace(0, 1, 200)[:, None] * (scene.goal - scene.start))) < r
    p = shortest_feasible_path(scene, r)
    assert p.exact and _path_clear(scene, p.points, r)
    # up to the opening at (2.2, 1.2 +- 0.25) and down again: at least the two straight legs to it
    via = np.array([2.2, 1.2 - 0.25 + r])
    assert p.length >= np.linalg.norm(via - scene.start) + np.linalg.norm(scene.goal - via) - 1e-6
    assert straight < p.length < 1.2 * straight
    crossing = p.points[np.argmin(np.abs(p.points[:, 0] - 2.2))]
    assert abs(crossing[1] - 1.2) < 0.25


@pytest.mark.parametrize("family,gens", [("test-id", ["paper"]), ("test-ood", None), ("test-id", ["paper-e1"])])
def test_generated_scenes_feasible_and_never_longer_than_the_grid(family, gens):
    for scene in family_scenes(family, 3, gens):
        r = scene.robot.r_min
        p = shortest_feasible_path(scene, r)
        assert _path_clear(scene, p.points, r)
        assert np.linalg.norm(scene.goal - scene.start) - 1e-9 <= p.length <= grid_reference_length(scene) + 1e-9


def test_raster_world_is_pulled_taut():
    # a raster wall with one opening, no circles: the grid path pulled taut, feasible within half a cell
    res = 0.05
    grid = np.zeros((60, 80), dtype=bool)
    grid[:, 38:42] = True
    grid[26:34, 38:42] = False
    scene = Scene("raster", [0, 0, 4, 3], [0.6, 0.6], [3.4, 2.4], np.zeros((0, 3)),
                  Occupancy(grid, res, np.zeros(2)))
    p = shortest_feasible_path(scene, scene.robot.r_min, res)
    g = feasible_path(scene, scene.robot.r_min, res)
    assert p.length < g.length
    assert len(p.points) <= 4        # start, about one vertex each side of the opening, goal
    assert _path_clear(scene, p.points, scene.robot.r_min - 0.5 * res)


def test_gap_within_half_a_cell_falls_back_to_the_taut_grid_path():
    # a circle leaves 2 r_min - 1 cm above the wall and none below the other: no exact disc path,
    # but the generators' grid check (half-cell accuracy) passes it, so the reference is the
    # taut grid path, feasible within half a cell
    rmin = 0.175
    scene = Scene("tight", [0, 0, 4, 1.2], [0.4, 0.6], [3.6, 0.6], np.array([[2.0, 0.84, 0.5]]))
    assert circle_world_path(scene.obstacles, scene.bounds, scene.start, scene.goal, rmin) is None
    assert feasible_path(scene, rmin) is not None
    p = shortest_feasible_path(scene, rmin)
    assert not p.exact and _path_clear(scene, p.points, rmin - 0.025)
    assert shortest_feasible_path(_blocked_doorway(), rmin).exact
