"""Classic baselines under identical sensing: A* references, potential field, CBF-QP, DWA."""

import numpy as np
import pytest

from grlsnam.methods import EpisodeSettings, names, run_method
from grlsnam.baselines.astar import run_astar, time_parameterise
from grlsnam.world.any_angle import reference_length
from grlsnam.baselines.cbf import CBFController, solve_cbf_qp
from grlsnam.baselines.local import run_local
from grlsnam.navigation.local_loop import LocalConfig
from grlsnam.demo import doorway_scene
from grlsnam.errors import GrlsnamInputError
from grlsnam.world.scene import Scene, scene_from_dict
from grlsnam.navigation.sensing import BeliefMap, SensingNoise

from .episodes import check_ending, jittered


def test_rigid_needs_rest_diameter_deformable_needs_min_diameter():
    narrow = doorway_scene(gap=0.5)   # 2 r_min = 0.35 < 0.5 < 0.7 = 2 r_rest
    assert run_astar(narrow, rigid=True)["termination"] == "no-path"
    ep = run_astar(narrow, rigid=False)
    assert ep["success"] and ep["min_scale"] < 1.0 and ep["collisions"] == 0
    wide = doorway_scene(gap=1.0)
    assert run_astar(wide, rigid=True)["success"]
    too_narrow = doorway_scene(gap=0.3)
    assert run_astar(too_narrow, rigid=False)["termination"] == "no-path"


def test_reference_length_is_shortest_feasible():
    # start and goal at centres of the 0.05 m cells (not on their edges): the answer holds for
    # any start within the cell, moved by --start-offset too
    scene = Scene("open", [0, 0, 6, 3], [0.525, 1.525], [5.525, 1.525], np.zeros((0, 3)))
    # any-angle: exactly the line (5 m, or the moved start's own line)
    assert reference_length(scene) == pytest.approx(np.linalg.norm(scene.goal - scene.start), abs=1e-12)
    assert reference_length(scene) == pytest.approx(5.0, abs=1e-5)
    wall = doorway_scene(gap=0.5)
    assert reference_length(wall) >= np.linalg.norm(wall.goal - wall.start) - 1e-9


def test_time_parameterisation_respects_speed_limit():
    pts = np.array([[0.0, 0.0], [2.0, 0.0], [2.0, 1.0]])
    traj = time_parameterise(pts, 0.03, 0.8, 2.0)
    step = np.linalg.norm(np.diff(traj, axis=0), axis=1)
    assert step.max() <= 0.8 * 0.03 + 1e-12 and np.allclose(traj[-1], [2.0, 1.0])


def test_cbf_constraint_holds_when_feasible():
    scene = Scene("behind", [0, 0, 5, 3], [0.8, 1.5], [4.2, 1.5], np.array([[2.5, 1.5, 0.4], [2.4, 2.6, 0.3]]))
    ep = run_local(scene, CBFController())
    check_ending(ep, scene)
    # the safety the constraint gives: a run whose QP was solved at every step with a negligible
    # slack kept out of contact (every start tried: solved throughout, slack <= 2e-5, success
    # 2.3 cm clear); a run that needed real slack may not claim it
    held = all(i["status"] == "solved" and i["slack"] <= 1e-3 for i in ep["controller_log"])
    if held:
        assert ep["termination"] in ("success", "stuck", "timeout") and ep["collisions"] == 0
    checked = 0
    for info in ep["controller_log"]:
        if info["status"] != "solved" or info["slack"] > 1e-6:
            continue
        u = np.array(info["u"])
        for h, g in zip(info["h"], info["grad"]):
            assert np.dot(g, u) + info["gamma"] * h >= -1e-5
            checked += 1
    assert checked > 100


def test_cbf_infeasible_qp_degrades_gracefully():
    # two opposite constraints that cannot both hold: the slack absorbs it, no exception
    u, slack, status = solve_cbf_qp(np.array([0.5, 0.0]), np.array([-0.5, -0.5]),
                                    np.array([[1.0, 0.0], [-1.0, 0.0]]), 2.0, 1e4, 0.8)
    assert "solved" in status and slack > 0.1 and np.all(np.isfinite(u))


def test_potential_field_u_trap_ends_stuck():
    # a U of circles opening towards the start, the goal right behind its bottom
    cup = [[3.0, y, 0.15] for y in np.linspace(0.9, 2.1, 7)]
    cup += [[x, 0.9, 0.15] for x in np.linspace(2.0, 2.8, 4)] + [[x, 2.1, 0.15] for x in np.linspace(2.0, 2.8, 4)]
    trap = Scene("u-trap", [0, 0, 5, 3], [1.0, 1.5], [3.6, 1.5], np.array(cup))
    ep = run_method("potential-field", trap, settings=EpisodeSettings(t_max=3000))
    check_ending(ep, trap, t_max=3000)
    assert ep["termination"] in ("stuck", "success")   # it stalls in the U or the stages lead it out
    ep_nostage = run_local(trap, __import__("grlsnam.baselines.potential_field", fromlist=["x"]).PotentialField(),
                           LocalConfig(t_max=3000, stage=__import__("grlsnam.navigation.stages", fromlist=["x"]).StageConfig(lookahead=50.0)))
    check_ending(ep_nostage, trap, t_max=3000)
    # the field's minimum on the U's axis of symmetry (start and goal on it) is a stable rest
    # point: every start near the axis ends there, stuck in front of the U
    assert ep_nostage["termination"] == "stuck", "straight attraction into the U is a local minimum"
    end = np.array(ep_nostage["trajectory"][-1])
    assert abs(end[1] - 1.5) < 0.05 and end[0] < 3.0


def test_dwa_does_not_freeze_with_goal_behind_obstacle():
    """The goal straight behind an obstacle: DWA turns instead of freezing. Which runs arrive is
    chaotic; most must (8 of 8 starts a millimetre apart did)."""
    base = Scene("behind", [0, 0, 5, 3], [0.8, 1.5], [4.2, 1.5], np.array([[2.5, 1.5, 0.4]]))
    scenes = jittered(base, 4)
    eps = [run_method("dwa", scene) for scene in scenes]
    for scene, ep in zip(scenes, eps):
        check_ending(ep, scene)
    assert sum(ep["success"] for ep in eps) >= 3, [ep["termination"] for ep in eps]


@pytest.mark.parametrize("method", names())
def test_every_method_same_fields_and_no_unsensed_reads(method):
    scene = doorway_scene(gap=1.0)
    ep = run_method(method, scene)
    for key in ("scene", "method", "success", "termination", "steps", "path_length", "min_clearance",
                "mean_clearance", "mapping_ratio", "collisions", "smoothness", "spl_straight", "trajectory"):
        assert key in ep, key
    assert ep["method"] == method
    if method.endswith("astar"):
        return  # global references read the true map by definition
    sensed = np.array(ep["sensed_true_obstacles"])
    unseen = np.nonzero(~sensed)[0]
    check_ending(ep, scene)
    if len(unseen):
        reduced = Scene(scene.name, scene.bounds, scene.start, scene.goal, np.delete(scene.obstacles, unseen[0], 0))
        # the same to the last bit, up to the contact with it if the run ended touching it unsensed
        again = run_method(method, reduced)["trajectory"]
        assert again[: len(ep["trajectory"])] == ep["trajectory"]
        if ep["termination"] != "collision":
            assert again == ep["trajectory"]


def test_unknown_method_rejected():
    with pytest.raises(GrlsnamInputError, match="--method"):
        run_method("rrt", doorway_scene())


def test_frame_distances_known_answers():
    from grlsnam.baselines.potential_field import frame_distances

    sq = np.array([[0.0, 0.0], [2.0, 0.0], [2.0, 1.0], [0.0, 1.0]])
    d, g = frame_distances(sq, np.array([0.5, 0.25]))
    assert sorted(np.round(d, 6).tolist()) == [0.25, 0.5, 0.75, 1.5]
    assert np.allclose(np.linalg.norm(g, axis=1), 1.0)
    d_out, _ = frame_distances(sq, np.array([-0.1, 0.5]))
    assert d_out.min() == pytest.approx(-0.1)


def test_astar_references_never_collide():
    """The scale comes from the exact clearance and the path keeps r_min + 1 cm at every cell
    centre: these test-ood scenes all ended in a 0.1-12 mm penetration with the grid clearance."""
    from grlsnam.world.families import family_scenes

    for scene in family_scenes("test-ood", 6, start=1):  # indices 1, 4 and 6 collided (2 and 5 were redrawn since)
        ep = run_astar(scene, rigid=False)
        assert ep["termination"] in ("success", "no-path"), (scene.name, ep["termination"])
        if ep["termination"] == "success":
            assert ep["collisions"] == 0 and ep["min_clearance"] > 0.005
    # rigid A* on the exact clearance too: it grazed a circle of this paper-world scene by 0.09 mm
    rigid = run_astar(family_scenes("test-id", 1, generators=["paper"], start=14)[0], rigid=True)
    assert rigid["termination"] == "success" and rigid["min_clearance"] > 0.005


def test_dwa_keeps_clear_of_what_it_sensed():
    """test-id 14: DWA used to command a rotation in place at 0.74 m/s; the real velocity lagged
    the command and the disc grazed a circle (-1.4 mm). It now brakes before turning in place."""
    from grlsnam.world.families import family_scenes

    scenes = jittered(family_scenes("test-id", 1, start=14)[0], 4)
    eps = [run_method("dwa", scene, seed=0) for scene in scenes]
    for scene, ep in zip(scenes, eps):
        check_ending(ep, scene)
        log = ep["controller_log"]   # the rule itself, at every step of every run
        speeds = np.linalg.norm(np.diff(np.array(ep["trajectory"]), axis=0), axis=1) / 0.03
        assert all(s < 0.1 for s, entry in zip(speeds, log) if entry["rotate_in_place"])
    # how close each run comes is chaotic (5.1-6.3 mm over 8 starts a millimetre apart; the graze
    # was -1.4 mm): at most one contact, and the typical run keeps half of those 5 mm
    assert sum(ep["termination"] == "collision" for ep in eps) <= 1
    assert np.median([ep["min_clearance"] for ep in eps]) > 0.0025, [ep["min_clearance"] for ep in eps]


def test_point_robot_variant_is_a_point_with_a_margin():
    """The authors' baseline robot: a point keeping 0.105 m passes a doorway the rigid disc of
    r_rest cannot, and its recorded clearance is the centre's (above the margin's scale here)."""
    scene = doorway_scene()
    assert 0.5 < 2 * scene.robot.rest_radius   # the disc cannot pass without a contact, which ends it first
    disc = run_method("cbf", scene)
    check_ending(disc, scene)
    assert not disc["success"] and disc["min_clearance"] < 0.1   # it stops at the wall, at its 2 cm margin
    scenes = jittered(scene, 4)
    points = [run_method("cbf-point", s) for s in scenes]
    for s, point in zip(scenes, points):
        check_ending(point, s)
        assert point["method"] == "cbf-point"
    # which runs arrive is chaotic: most must (8 of 8 did); none comes near the margin's scale
    assert sum(p["success"] for p in points) >= 3, [p["termination"] for p in points]
    assert min(p["min_clearance"] for p in points) > 0.1   # 0.227 m on every start tried
    with pytest.raises(GrlsnamInputError, match="local.robot"):
        LocalConfig(robot="wheel")


def test_cbf_braking_barrier_keeps_the_margin_at_speed():
    """A disc arriving at 0.8 m/s head-on at a circle, commands reaching the velocity at most
    a_max dt per step: the distance-only barrier overshoots its 2 cm margin by about 1 cm (the
    0.16 mm graze of a clutter scene), the braking-distance barrier keeps it."""
    from grlsnam.baselines.cbf import braking_barrier
    from grlsnam.navigation.local_loop import saturate
    from grlsnam.baselines.sensed_world import SensedWorld

    h = braking_barrier(np.array([0.5, 0.5]), np.array([[-1.0, 0.0], [1.0, 0.0]]), np.array([0.8, 0.0]), 2.0)
    assert h == pytest.approx([0.5 - 0.8 ** 2 / 4.0, 0.5])   # only the obstacle approached is tightened
    scene = scene_from_dict({"format": "grlsnam-scene/1", "name": "head-on", "bounds": [-1, -2, 4, 2],
                             "start": [0, 0], "goal": [3, 0], "robot": {"rest_radius": 0.35},
                             "obstacles": [{"center": [1.6, 0.0], "radius": 0.3}]})
    closest = {}
    for a_max in (np.inf, 2.0):   # inf: the barrier on the distance alone
        bm = BeliefMap(scene, SensingNoise(), np.random.default_rng(0))
        bm.sense(np.array([1.0, 0.0]), 3.0)
        ctrl = CBFController()
        ctrl.reset(scene, 0.35, a_max)
        x, v, d = np.zeros(2), np.array([0.8, 0.0]), np.inf
        for _ in range(100):
            u, _ = ctrl.control(x, v, scene.goal, scene.goal, SensedWorld(bm), 0.03)
            v = saturate(v, u, 0.03, 2.0, 0.8)
            x = x + v * 0.03
            d = min(d, np.linalg.norm(x - [1.6, 0.0]) - 0.3 - 0.35)
        closest[a_max] = d
    assert closest[2.0] >= ctrl.margin - 1e-3
    assert closest[np.inf] < ctrl.margin - 5e-3
