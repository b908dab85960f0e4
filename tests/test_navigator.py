"""The navigator (Algorithm 3) as a user would run it, plus its parts: sensing, stages, adaptation."""

import json
import subprocess
import sys

import numpy as np
import pytest

from grlsnam.navigation.adaptation import AdaptationConfig, SecantAdapter
from grlsnam.demo import doorway_scene
from grlsnam.world.families import family_scenes
from grlsnam.world.generators import generate
from grlsnam.navigation.navigator import NavigatorConfig, navigate
from grlsnam.navigation.policies import SensorConfig, SensorPolicy
from grlsnam.world.scene import Occupancy, Scene
from grlsnam.navigation.sensing import BeliefMap, SensingNoise, circle_overlaps_window
from grlsnam.navigation.stages import StageManager

from .episodes import check_ending, check_navigator_episode, jittered


def test_doorway_success_and_squeeze():
    """The ring squeezes through a doorway narrower than its rest diameter. Which of several
    starts a millimetre apart succeed is chaotic: most of them must (16 of 16 did), and every one
    that does went through the gap shrunk (a full-size ring cannot pass without a contact)."""
    base = doorway_scene(gap=0.5)
    assert 0.5 < 2 * base.robot.rest_radius
    scenes = jittered(base, 8)
    cfg = NavigatorConfig(t_max=900)
    eps = navigate(scenes, cfg)
    for scene, ep in zip(scenes, eps):
        check_navigator_episode(ep, scene, cfg)
        for key in ("steps", "path_length", "mean_clearance", "mapping_ratio", "smoothness", "trajectory"):
            assert key in ep
        assert 0 < ep["mapping_ratio"] < 1
        if ep["success"]:   # the wall of posts spans the room: a success crossed x = 2.2 in the gap
            log = ep["log"]
            c = np.array(log["center"])
            in_gap = np.abs(c[:, 0] - 2.2) < 0.1
            assert in_gap.any() and np.min(np.array(log["scale"])[in_gap]) < 1.0
            assert ep["min_clearance"] > 0
    assert sum(ep["success"] for ep in eps) >= 6, [ep["termination"] for ep in eps]


def test_never_sensed_obstacle_changes_nothing():
    scene = generate("gates", 100000)
    cfg = NavigatorConfig(t_max=250)
    a = navigate([scene], cfg)[0]
    unseen = np.nonzero(~np.array(a["sensed_true_obstacles"]))[0]
    assert len(unseen) > 3
    drop = unseen[len(unseen) // 2]
    reduced = Scene(scene.name, scene.bounds, scene.start, scene.goal, np.delete(scene.obstacles, drop, 0))
    b = navigate([reduced], cfg)[0]
    # the same to the last bit up to a's end; a run that ended touching the dropped (unsensed)
    # obstacle is the one way the two may part, and then only after it
    n = len(a["trajectory"])
    assert b["trajectory"][:n] == a["trajectory"]
    assert a["log"]["beta"] == b["log"]["beta"][: n - 1] and a["log"]["window"] == b["log"]["window"][: n - 1]
    if a["termination"] != "collision":
        assert a["trajectory"] == b["trajectory"] and a["termination"] == b["termination"]


def test_batched_lockstep_equals_single_runs():
    scenes = [generate("clutter", 100001), generate("gates", 100004)]
    cfg = NavigatorConfig(t_max=120)
    both = navigate(scenes, cfg)
    for s, ep in zip(scenes, both):
        alone = navigate([s], cfg)[0]
        assert alone["trajectory"] == ep["trajectory"]


def test_timeout_and_stuck():
    # 15 steps: too few to arrive (the goal is metres away), to be stuck (the rule needs 50) or to
    # reach an obstacle (the ring stays over 0.2 m clear): a timeout, whatever the trajectory
    scene = generate("gates", 100002)
    cfg = NavigatorConfig(t_max=15)
    ep = navigate([scene], cfg)[0]
    check_navigator_episode(ep, scene, cfg)
    assert np.linalg.norm(scene.goal - scene.start) > 1.0 and cfg.stuck_window > 15
    assert ep["termination"] == "timeout" and ep["steps"] == 15 and ep["min_clearance"] > 0.1
    # the goal sits inside a closed ring of circles (neighbours overlap): no start outside it can
    # reach it without crossing a circle, and a contact ends the episode first. The ring ends
    # against the circles, stuck (or still pushing at the time limit); a collision could only be
    # with a circle not yet sensed: one it had sensed it must never cross (the physics' guard)
    ring = [[4.0 + 0.7 * np.cos(a), 2.0 + 0.7 * np.sin(a), 0.2] for a in np.linspace(0, 2 * np.pi, 13)[:-1]]
    assert 2 * 0.7 * np.sin(np.pi / 12) < 2 * 0.2, "neighbouring circles overlap: the ring is closed"
    trap = Scene("trap", [0, 0, 6, 4], [1.0, 2.0], [4.0, 2.0], np.array(ring))
    cfg = NavigatorConfig(t_max=1500)
    traps = jittered(trap, 3)
    for scene, ep in zip(traps, navigate(traps, cfg)):
        check_navigator_episode(ep, scene, cfg)
        assert not ep["success"] and ep["termination"] in ("stuck", "timeout", "collision"), ep["termination"]
        assert ep.get("sensed_penetrations", 0) == 0
        if ep["termination"] == "collision":   # then with a circle it had not sensed (noise-free map)
            assert ep.get("true_contacts_unsensed", 1) >= 1
        # the centre never entered the free disc round the goal (radius 0.7 - 0.2) inside the circles
        assert np.linalg.norm(np.array(ep["trajectory"]) - trap.goal, axis=1).min() > 0.5


def test_ablation_switches_change_what_they_switch():
    """Each switch changes the episode, and in the way it names: no adaptation keeps E.2's beta,
    no port keeps u_f = 0, a rigid ring keeps s = 1, a fixed sensor keeps the window's margin
    round the ring, no waypoints drives at the stage exit itself, the per-sample goal force changes
    the forces (and so the path); none collides."""
    from grlsnam.navigation.navigator import Navigator
    scene = doorway_scene(gap=0.9)
    r = scene.robot

    def run(**kw):
        cfg = NavigatorConfig(t_max=200, **kw)
        nav = Navigator([scene], cfg)
        goals = []
        ep = nav.run(on_step=lambda t, n, a: goals.append((n.controls.goal.numpy()[0].copy(), n.stage_exit[0].copy())))[0]
        check_navigator_episode(ep, scene, cfg)
        # 200 steps towards a doorway wider than the ring: every switch keeps it 0.10-0.22 m clear
        # (from starts a millimetre apart too), far from any contact
        assert ep["collisions"] == 0
        # the window's margin round the ring when it was sensed (every T_y steps, from the scale the
        # step before ended with)
        sensed = np.arange(10, len(ep["log"]["t"]), 10)
        margin = (np.array(ep["log"]["window"])[sensed, 2]
                  - np.array(ep["log"]["scale"])[sensed - 1] * r.rest_radius * r.shrink)
        return ep, np.array(goals), margin

    base, base_goals, base_margin = run()
    assert max(np.abs(base["log"]["port"])) > 0.01 and len(set(base["log"]["beta"])) > 1
    assert np.ptp(base_margin) > 0.05 and min(base["log"]["scale"]) < 0.9
    assert np.abs(base_goals[:, 0] - base_goals[:, 1]).max() > 0.1     # waypoints ahead, not the exit
    for kw in ({"adapt": False}, {"port": False}, {"deform": False}, {"sensor_adapt": False}, {"waypoints": False},
               {"goal_per_sample": True}):
        ep, goals, margin = run(**kw)
        assert ep["trajectory"] != base["trajectory"], kw
        if "adapt" in kw:
            assert set(ep["log"]["beta"]) == {2.0}
        if "port" in kw:
            assert set(ep["log"]["port"]) == {0.0}
        if "deform" in kw:
            assert ep["min_scale"] == pytest.approx(1.0)
        if "sensor_adapt" in kw:
            assert np.ptp(margin) < 1e-6
        if "waypoints" in kw:
            assert np.abs(goals[1:, 0] - goals[1:, 1]).max() < 1e-6   # float32 controls


def test_sensing_window_and_belief():
    c = np.array([[1.0, 0.0], [2.0, 2.0], [0.0, 0.6]])
    assert circle_overlaps_window(c, np.array([0.1, 0.5, 0.11]), np.zeros(2), 0.5).tolist() == [False, False, True]
    scene = Scene("s", [0, 0, 4, 4], [0.5, 0.5], [3.5, 3.5], np.array([[2.0, 2.0, 0.3], [3.0, 0.5, 0.2]]))
    bm = BeliefMap(scene)
    assert len(bm.sense(np.array([0.5, 0.5]), 0.5)["circles"]) == 0 and bm.tree is None
    r0 = bm.mapping_ratio()
    got = bm.sense(np.array([1.6, 1.6]), 0.2)["circles"]
    assert len(got) == 1 and np.allclose(got[0], [2.0, 2.0, 0.3])
    assert bm.mapping_ratio() > r0 and bm.near(np.array([1.5, 1.5]), 0.5).tolist() == [0]
    again = bm.sense(np.array([1.6, 1.6]), 0.2)["circles"]
    assert len(again) == 0, "an obstacle is detected once"


def test_sensing_noise_is_seeded():
    scene = Scene("s", [0, 0, 4, 4], [0.5, 0.5], [3.5, 3.5], np.array([[2.0, 2.0, 0.3]]))
    noise = SensingNoise(position_sigma=0.05, radius_error=0.2, false_positive_rate=2.0)
    a = BeliefMap(scene, noise, np.random.default_rng(3))
    b = BeliefMap(scene, noise, np.random.default_rng(3))
    for bm in (a, b):
        bm.sense(np.array([2.0, 2.0]), 0.6)
    assert np.array_equal(a.known, b.known)
    assert len(a.known) >= 1 and not np.allclose(a.known[0], [2.0, 2.0, 0.3])
    with pytest.raises(Exception, match="noise.miss_probability"):
        SensingNoise(miss_probability=1.5)


def test_stage_manager_uses_only_the_sensed_map():
    scene = generate("gates", 100000)
    bm = BeliefMap(scene)
    sm = StageManager(bm, scene.goal, 0.35, 0.175)
    st, changed = sm.update(scene.start)
    assert changed and st.index == 0 and not st.is_last
    along = (st.exit - scene.start) @ st.axis
    assert 0 < np.linalg.norm(st.exit - scene.start) <= 2.6 and along > 0
    # nothing sensed: the planned path is the straight line (unknown space is free)
    assert np.allclose(st.path[-1], scene.goal) and len(st.path) > 2
    straight = np.linalg.norm(scene.goal - scene.start)
    assert np.sum(np.linalg.norm(np.diff(st.path, axis=0), axis=1)) < straight * 1.1
    bm.sense(np.array([2.0, 1.8]), 1.5)
    st2, _ = sm.update(scene.start)
    assert sm.replans == 1 and st2.path is not st.path
    far, _ = sm.update(st2.exit + 0.01)
    assert far.index == 1


def test_secant_adapter_moves_weights_the_right_way():
    ad = SecantAdapter(2, AdaptationConfig())
    active = np.array([True, False])
    args = dict(beta=np.array([2.0, 2.0]), lam=np.ones(2), mu=np.array([0.1, 0.1]))
    # robot 0: clearance below target -> stronger barrier, weaker goal pull
    beta, lam, mu, alpha, u, r, dy = ad.step(active, np.array([0.05, 0.05]), np.array([3.0, 3.0]),
                                             np.array([0.2, 0.2]), alpha_ids=[[7], [7]], alpha_vals=[[1.5], [1.5]],
                                             **args)
    assert alpha[0][0] > 1.5 and beta[0] < 2.0 and dy[0, 0] < 0
    assert beta[1] == 2.0 and alpha[1][0] == 1.5 and u[1] == 0.0, "inactive robots keep their values"
    # far from obstacles and slow -> speed up (beta up or mu down) and push the port forward
    ad2 = SecantAdapter(1)
    beta, lam, mu, alpha, u, r, dy = ad2.step(np.array([True]), np.array([0.6]), np.array([3.0]), np.array([0.05]),
                                              np.array([2.0]), np.ones(1), np.array([0.1]), [[]], [[]])
    assert beta[0] > 2.0 or mu[0] < 0.1
    assert u[0] > 0
    cfg = AdaptationConfig()
    for _ in range(200):  # boxes hold however hard it pushes
        beta, lam, mu, alpha, u, r, dy = ad2.step(np.array([True]), np.array([0.6]), np.array([3.0]),
                                                  np.array([0.0]), beta, lam, mu, [[]], [[]])
    assert cfg.beta_box[0] <= beta[0] <= cfg.beta_box[1] and cfg.mu_box[0] <= mu[0] <= cfg.mu_box[1]
    assert abs(u[0]) <= cfg.u_max


def test_sensor_energy_gradient_matches_finite_differences():
    cfg = SensorConfig(step=0.0)
    pol = SensorPolicy(1, cfg)
    centers, heading, ext = np.array([[0.0, 0.0]]), np.array([[1.0, 0.0]]), np.array([0.34])
    obs = [np.array([[1.0, 0.3, 0.2], [0.5, -0.8, 0.3], [-1.0, 0.2, 0.2]])]
    free = [np.array([[1.2, 0.0], [2.0, 0.1]])]

    def energy(h, a):
        pol.y.assign(np.array([[h, a]]))
        return pol.query(centers, heading, ext, obs, free, 0).qoi["energy"][0, 0]

    h, a, eps = 0.5, 0.2, 1e-6
    pol.y.assign(np.array([[h, a]]))
    g = pol.query(centers, heading, ext, obs, free, 0).scores[0][0]
    fd = [(energy(h + eps, a) - energy(h - eps, a)) / (2 * eps), (energy(h, a + eps) - energy(h, a - eps)) / (2 * eps)]
    assert np.allclose(g, fd, rtol=1e-6, atol=1e-8)
    # a larger window costs energy in empty space: the flow shrinks it to the minimum
    pol2 = SensorPolicy(1, SensorConfig())
    y = pol2.query(centers, heading, ext, [np.zeros((0, 3))], [np.zeros((0, 2))], 30).qoi["y"]
    assert y[0, 0] == pytest.approx(SensorConfig().h_min)


def test_navigate_cli(tmp_path):
    out = tmp_path / "nav"
    r = subprocess.run([sys.executable, "-m", "grlsnam", "navigate", "--generator", "gates", "--seed", "100004",
                        "--out", str(out), "--quiet", "--t-max", "200", "--animate"], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    ep = json.loads((out / "episode.json").read_text())
    for k in ("success", "termination", "steps", "path_length", "min_clearance", "mean_clearance",
              "mapping_ratio", "collisions", "smoothness", "trajectory"):
        assert k in ep
    # the record is the episode of this scene (its start included) and consistent with its trajectory
    check_ending(ep, generate("gates", 100004), t_max=200)
    assert (out / "rollout.png").stat().st_size > 10_000 and (out / "trace.png").stat().st_size > 10_000
    assert (out / "rollout.gif").read_bytes()[:6] in (b"GIF89a", b"GIF87a")
    bad = subprocess.run([sys.executable, "-m", "grlsnam", "navigate", "--generator", "gates", "--out", str(out / "x")],
                         capture_output=True, text=True)
    assert bad.returncode == 2 and "--seed" in bad.stderr and not (out / "x").exists()


def test_twenty_test_id_scenes():
    """Issue acceptance: 20 test-id gates/clutter scenes, >= 90 % success (120 of 120 from six sets
    of starts a millimetre apart), no collision (a margin of one: which episodes of a set end how
    is chaotic; none may cross an obstacle it sensed), and the ring shrinks inside gates narrower
    than its rest diameter."""
    scenes = family_scenes("test-id", 20, generators=["gates", "clutter"])
    eps = navigate(scenes)
    for s, e in zip(scenes, eps):
        check_navigator_episode(e, s)
    assert np.mean([e["success"] for e in eps]) >= 0.9
    assert sum(e["termination"] == "collision" for e in eps) <= 1
    for s, e in zip(scenes, eps):
        for g in s.meta.get("gates", []):
            if g["gap"] < 2 * s.robot.rest_radius and e["success"]:
                c = np.array(e["log"]["center"])
                near = np.abs(c[:, 0] - g["x"]) < 0.1
                assert np.min(np.array(e["log"]["scale"])[near]) < 1.0


def test_dungeon_raster_scene_uses_the_sensed_raster():
    from grlsnam.world.dungeon import load_dungeon

    from .conftest import DATA

    scene = load_dungeon(DATA / "dungeon" / "1.png", resolution=0.05)
    nav_cfg = NavigatorConfig(t_max=150)
    from grlsnam.navigation.navigator import Navigator

    nav = Navigator([scene], nav_cfg)
    ep = nav.run()[0]
    check_navigator_episode(ep, scene, nav_cfg)
    bm = nav.beliefs[0]
    assert bm.known_raster.grid.sum() > 0, "walls were sensed"
    assert bm.known_raster.grid.sum() < 0.1 * scene.occupancy.grid.sum(), "only what the windows covered"
    # 150 steps from rest: the ring moves 1.6 m (+-0.03 m over starts a millimetre apart) and keeps
    # clear of the walls; these bounds have a wide margin
    assert ep["collisions"] == 0 and np.isfinite(ep["min_clearance"]) and ep["mapping_ratio"] < 0.05
    assert ep["path_length"] > 1.0


def test_noisy_estimates_refine_and_false_positives_avoid_the_robot():
    scene = Scene("s", [0, 0, 4, 4], [0.5, 0.5], [3.5, 3.5], np.array([[2.0, 2.0, 0.3]]))
    bm = BeliefMap(scene, SensingNoise(position_sigma=0.1), np.random.default_rng(0))
    bm.sense(np.array([2.0, 2.0]), 0.8)
    first = np.linalg.norm(bm.known[0, :2] - [2.0, 2.0])
    for _ in range(200):
        bm.sense(np.array([2.0, 2.0]), 0.8)
    assert len(bm.known) == 1 and np.linalg.norm(bm.known[0, :2] - [2.0, 2.0]) < max(0.02, first)
    fp = BeliefMap(scene, SensingNoise(false_positive_rate=5.0), np.random.default_rng(1))
    for _ in range(20):
        fp.sense(np.array([1.0, 1.0]), 0.8, robot=(np.array([1.0, 1.0]), 0.35))
    spurious = fp.known[np.array(fp.known_ids) == -1]
    assert len(spurious) > 20
    assert np.all(np.linalg.norm(spurious[:, :2] - [1.0, 1.0], axis=1) > 0.35 + spurious[:, 2])


def test_vectorised_secant_adapter_matches_the_per_robot_loop():
    """The batched adapter reproduces the per-robot loop reference step by step: active sets that
    change (ids enter and leave), robots that finish, new obstacle ids beyond the initial table,
    weights at their bounds, ports applied from outside, robots arriving (the targets' taper),
    clearance targets capped by the passage (m_target)."""
    from tests.secant_reference import LoopSecantAdapter

    rng = np.random.default_rng(5)
    B, cfg = 6, AdaptationConfig()
    fast, ref = SecantAdapter(B, cfg), LoopSecantAdapter(B, cfg)
    beta, lam, mu = np.full(B, 2.0), np.ones(B), np.full(B, 0.1)
    alpha = {}
    active = np.ones(B, dtype=bool)
    for t in range(40):
        if t == 25:
            active[[1, 4]] = False
        ids = [sorted(rng.choice(200, size=rng.integers(0, 9), replace=False).tolist()) if t % 3 else
               list(range(b, b + 3)) for b in range(B)]
        # new obstacles start mid-box or at a bound (the box-aware solve drops a blocked weight)
        vals = [[alpha.setdefault((b, i), float(rng.choice([cfg.alpha_box[0], 1.5, cfg.alpha_box[1]])))
                 for i in ids[b]] for b in range(B)]
        clr, dist, speed = rng.uniform(0.0, 0.4, B), rng.uniform(0.05, 3.0, B), rng.uniform(0.0, 0.6, B)
        port = rng.uniform(-1, 1, B) if t % 2 else None   # the applied port, or the adapter's last
        # what the sensed passage allows (<= m_safe, the navigator's cap), or no cap
        m_target = rng.uniform(0.0, cfg.m_safe, B) if t % 4 == 1 else None
        out_f = fast.step(active, clr, dist, speed, beta, lam, mu, ids, vals, m_target=m_target, port=port)
        out_r = ref.step(active, clr, dist, speed, beta, lam, mu, ids, vals, m_target=m_target, port=port)
        for k in (0, 1, 2, 4, 5, 6):
            np.testing.assert_allclose(out_f[k], out_r[k], rtol=1e-7, atol=1e-9)
        for b in range(B):
            np.testing.assert_allclose(out_f[3][b][: len(ids[b])], out_r[3][b], rtol=1e-7, atol=1e-9)
            for i, a in zip(ids[b], out_f[3][b]):
                alpha[(b, i)] = float(a)
        beta, lam, mu = out_f[0], out_f[1], out_f[2]


def _rasterise_all(belief, resolution):
    """Every known circle rasterised from scratch (cell blocked if its centre is inside)."""
    b = belief.scene.bounds
    w, h = int(round((b[2] - b[0]) / resolution)), int(round((b[3] - b[1]) / resolution))
    gx, gy = np.meshgrid(b[0] + (np.arange(w) + 0.5) * resolution, b[1] + (np.arange(h) + 0.5) * resolution)
    grid = np.zeros((h, w), dtype=bool)
    for cx, cy, r in belief.map_circles():
        grid |= (gx - cx) ** 2 + (gy - cy) ** 2 <= r * r
    return grid


@pytest.mark.parametrize("noise", [SensingNoise(), SensingNoise(position_sigma=0.03, radius_error=0.1)])
def test_incremental_known_occupancy_equals_a_fresh_rasterisation(noise):
    from grlsnam.navigation.stages import KnownOccupancy
    scene = generate("clutter", 3)
    bm = BeliefMap(scene, noise, np.random.default_rng(5))
    inc = KnownOccupancy(bm, 0.05)
    seen = []
    for a in np.linspace(0.0, 1.0, 12):
        p = scene.start + a * (scene.goal - scene.start)
        bm.sense(p, 0.9)
        bm.sense(p, 0.9)  # seeing the same obstacles again re-measures them under noise
        grid = inc.grid().grid
        assert np.array_equal(grid, _rasterise_all(bm, 0.05))
        seen.append(int(grid.sum()))
    assert seen[-1] > seen[0] > 0   # the map grew along the way


def test_clearance_stack_matches_each_stage_manager():
    """The padded stack looks up what each manager's own map says, for scenes of different grid
    sizes side by side (a dungeon map beside clutter), inside and outside each robot's bounds."""
    from grlsnam.navigation.stages import ClearanceStack
    from pathlib import Path
    from grlsnam.world.dungeon import load_dungeon
    dungeon = Path(__file__).resolve().parents[1] / "grlsnam" / "data" / "dungeon" / "test" / "1.png"
    scenes = [generate("clutter", s) for s in (11, 12)] + [load_dungeon(dungeon)]
    managers = []
    for sc in scenes:
        bm = BeliefMap(sc)
        bm.sense(sc.start + 0.5, 1.2)
        managers.append(StageManager(bm, sc.goal, 0.35, 0.175))
    assert len({(m._known.h, m._known.w) for m in managers}) == 2, "the test needs two grid sizes"
    stack = ClearanceStack(managers)
    rng = np.random.default_rng(0)
    pos = np.column_stack([rng.uniform(-0.5, 10.0, 3), rng.uniform(-0.5, 4.0, 3)])  # some outside the bounds
    assert np.all(np.isinf(stack.lookup(pos)))  # nothing planned yet, as free_clearance says
    for b, (m, sc) in enumerate(zip(managers, scenes)):
        m.update(sc.start)
        assert stack.refresh(b) and not stack.refresh(b)   # a new plan is copied once
    for _ in range(20):
        pos = np.column_stack([rng.uniform(-0.5, 12.0, 3), rng.uniform(-0.5, 12.0, 3)])
        want = np.array([m.free_clearance(p) for m, p in zip(managers, pos)])
        assert np.array_equal(stack.lookup(pos), want)
    assert np.any(np.isfinite(want))


def test_dhat_has_one_source_the_robot():
    """A scene's robot.dhat sets the barrier's d_hat, the active set's reach and the sensor's first
    margin alike, and no configuration keeps a d_hat of its own (NavigatorConfig.dhat,
    SensorConfig.h0 and LocalConfig.window_margin used to: the local baselines' and the RL
    environments' sensing window reaches robot.dhat beyond the body too)."""
    from dataclasses import fields, replace

    from grlsnam.envs.core import EnvConfig
    from grlsnam.navigation.local_loop import LocalConfig
    from grlsnam.navigation.navigator import Navigator
    from grlsnam.navigation.policies import SensorConfig
    from grlsnam.world.scene import Scene

    base = Scene("d", [0, 0, 6, 3], [0.6, 1.5], [5.4, 1.5], np.array([[3.0, 0.4, 0.3]]))
    for dhat in (0.5, 1.0):
        scene = Scene("d", base.bounds, base.start, base.goal, base.obstacles, robot=replace(base.robot, dhat=dhat))
        nav = Navigator([scene])
        assert nav.dhat == dhat and float(nav.model.model.dhat) == pytest.approx(dhat)
        assert nav.sensor.y.numpy()[0, 0] == dhat
    for cls in (NavigatorConfig, LocalConfig, EnvConfig, SensorConfig):
        assert not {f.name for f in fields(cls)} & {"dhat", "h0", "window_margin"}, cls.__name__


def test_config_checks_name_the_field_and_take_numpy_numbers():
    """The shared field checks (grlsnam.errors.require_ints / require_numbers): a bool is not an
    integer, a string or None is not a number, numpy scalars are numbers, and the error names the
    field; optional fields may be None."""
    from grlsnam.navigation.local_loop import LocalConfig
    from grlsnam.errors import GrlsnamInputError
    from grlsnam.navigation.sensing import MapUncertainty, SensingNoise

    bad = [(NavigatorConfig, dict(T_y=True), "navigator.T_y"), (NavigatorConfig, dict(t_max=0), "navigator.t_max"),
           (NavigatorConfig, dict(velocity_noise="0.1"), "navigator.velocity_noise"),
           (NavigatorConfig, dict(stuck_distance=None), "navigator.stuck_distance"),
           (NavigatorConfig, dict(goal_tolerance=0.0), "navigator.goal_tolerance"),
           (MapUncertainty, dict(retract_after=True), "mapping.retract_after"),
           (SensingNoise, dict(position_sigma=float("nan")), "noise.position_sigma"),
           (LocalConfig, dict(point_margin=float("nan")), "local.point_margin")]
    for cls, kw, field in bad:
        with pytest.raises(GrlsnamInputError, match=field.replace(".", r"\.")):
            cls(**kw)
    assert NavigatorConfig(stuck_path=None, t_max=5).stuck_path is None
    assert SensingNoise(position_sigma=np.float32(0.1)).position_sigma == np.float32(0.1)


def test_through_contact_counts_contacts_and_goes_on():
    """The paper's Table 6 way: the same run that ends at its first contact (ours) goes on through
    it with the switch, counting every step in contact; up to the contact both agree. A blind ring
    (every detection missed) drives along the doorway's axis into a gap narrower than itself: a
    contact that no trajectory avoids. Kicked runs (Table 6's velocity noise) agree up to their
    first contact, or all the way when they have none."""
    from grlsnam.navigation.sensing import SensingNoise

    scene = doorway_scene()
    assert 0.5 < 2 * scene.robot.rest_radius
    blind = dict(noise=SensingNoise(miss_probability=1.0), t_max=600)
    ours = navigate([scene], NavigatorConfig(**blind))[0]
    theirs = navigate([scene], NavigatorConfig(through_contact=True, **blind))[0]
    check_navigator_episode(ours, scene, NavigatorConfig(**blind))
    check_navigator_episode(theirs, scene, NavigatorConfig(through_contact=True, **blind))
    assert ours["known_obstacles"] == 0
    assert ours["termination"] == "collision" and ours["collisions"] == 1 and ours["contact_events"] == 1
    assert theirs["steps"] > ours["steps"]
    assert theirs["collisions"] > 1 and theirs["collisions"] >= theirs["contact_events"] >= 1
    assert theirs["config"]["through_contact"]
    n = ours["steps"]
    assert np.array_equal(np.array(theirs["trajectory"])[: n + 1], np.array(ours["trajectory"]))
    kicked = dict(velocity_noise=0.3, t_max=300)
    seeds = [3, 4]
    ours = navigate([scene] * 2, NavigatorConfig(**kicked), seeds=seeds)
    theirs = navigate([scene] * 2, NavigatorConfig(through_contact=True, **kicked), seeds=seeds)
    for o, t in zip(ours, theirs):
        check_navigator_episode(o, scene, NavigatorConfig(**kicked))
        check_navigator_episode(t, scene, NavigatorConfig(through_contact=True, **kicked))
        n = o["steps"]
        assert np.array_equal(np.array(t["trajectory"])[: n + 1], np.array(o["trajectory"]))
        if o["termination"] == "collision":
            assert o["collisions"] == 1 and t["collisions"] >= 1 and t["steps"] >= n
        else:
            assert t["trajectory"] == o["trajectory"] and t["collisions"] == 0


def test_a_moving_ring_is_not_stuck():
    """The stuck rule needs a small net displacement *and* a short path: a U-turn at speed (net 7 mm,
    path 0.63 m over the window, as a paper-world run after a re-plan) is not stuck."""
    from grlsnam.navigation.episode import is_stuck

    s = np.linspace(0.0, np.pi, 51)
    uturn = np.stack([0.3 * np.sin(s), 0.0035 * s / np.pi], 1)  # 0.3 m out and back again
    assert np.linalg.norm(uturn[-1] - uturn[0]) < 0.01 and np.sum(np.linalg.norm(np.diff(uturn, axis=0), axis=1)) > 0.5
    still = np.zeros((51, 2)) + np.linspace(0, 0.004, 51)[:, None]
    assert not is_stuck(uturn, 0.01) and is_stuck(still, 0.01)
    assert is_stuck(uturn, 0.01, path=None)  # the net displacement alone called it stuck
    # batched as the navigator keeps it: (W+1, B, 2)
    both = np.stack([uturn, still], 1)
    assert is_stuck(both, 0.01).tolist() == [False, True]
    # a paper-world scene whose run U-turned after a re-plan and ended "stuck" at step 168 while
    # moving: no run of it may end stuck unless the last window's path was short too (checked on
    # each record), and most of them arrive (6 of 6 did)
    scene = family_scenes("test-ood", 1, generators=["paper"], start=13)[0]
    scenes = jittered(scene, 4)
    eps = navigate(scenes)
    for s, ep in zip(scenes, eps):
        check_navigator_episode(ep, s)
    assert sum(ep["success"] for ep in eps) >= 3, [ep["termination"] for ep in eps]


def test_secant_adapter_survives_an_overflowing_secant():
    """A ring thrown out of a deep penetration (run through contact) made the secant Jacobian
    overflow and np.linalg.solve raise "Singular matrix", ending the episode in an exception.
    Now that robot gets no update that step, its Jacobians restart from the prior, and the other
    robot adapts as before."""
    from grlsnam.navigation.adaptation import PRIOR_BASE

    ad, ref = SecantAdapter(2), SecantAdapter(1)
    ad.J_base[0] = 1e200
    args = (np.array([0.05, 0.05]), np.array([3.0, 3.0]), np.array([0.2, 0.2]), np.array([2.0, 2.0]),
            np.ones(2), np.array([0.1, 0.1]), [[7], [7]], [[1.5], [1.5]])
    beta, lam, mu, alpha, u, r, dy = ad.step(np.array([True, True]), *args)
    assert beta[0] == 2.0 and alpha[0][0] == 1.5 and np.all(np.isfinite(u))
    assert np.array_equal(ad.J_base[0], PRIOR_BASE)
    one = ref.step(np.array([True]), *[a[1:] for a in args])
    assert beta[1] == one[0][0] and alpha[1][0] == one[3][0][0]
    # a non-finite Jacobian and a non-finite observable (clearance -inf): no NaN reaches any output
    ad.J_alpha[1, 7] = np.nan
    bad = list(args)
    bad[0] = np.array([-np.inf, 0.05])
    out = ad.step(np.array([True, True]), *bad)
    assert all(np.all(np.isfinite(np.asarray(o, dtype=float))) for o in (out[0], out[1], out[2], out[4]))
    assert np.all(np.isfinite(ad.J_alpha)) and np.all(np.isfinite(ad.P))


def test_frame_rollout_is_for_the_log_only():
    """pi_f's T_f-step rollout feeds only the log's frame_speed: without it (the default) the
    episode is the same to the last bit, and with it every logged step has a finite QoI_f."""
    scene = generate("clutter", 100001)
    off = navigate([scene], NavigatorConfig(t_max=120))[0]
    on = navigate([scene], NavigatorConfig(t_max=120, frame_rollout=True))[0]
    assert off["trajectory"] == on["trajectory"] and off["log"]["beta"] == on["log"]["beta"]
    assert all(v is None for v in off["log"]["frame_speed"])
    assert all(v is not None and np.isfinite(v) and v >= 0 for v in on["log"]["frame_speed"])
    assert max(on["log"]["frame_speed"]) > 0.05


def test_the_ring_backs_out_of_a_dead_end():
    """A pocket the straight plan runs into (its far wall unsensed until the ring is inside): the
    ring enters, senses the end wall, re-plans, turns round and reaches the goal round the pocket;
    neither "stuck" nor a collision ends it while it turns."""
    res = 0.05
    grid = np.zeros((100, 160), dtype=bool)

    def wall(x0, y0, x1, y1):
        grid[round(y0 / res):round(y1 / res), round(x0 / res):round(x1 / res)] = True

    wall(2.5, 1.6, 5.0, 1.8)
    wall(2.5, 3.2, 5.0, 3.4)
    wall(4.8, 1.6, 5.0, 3.4)   # the dead end's far wall
    scene = Scene("dead-end", [0, 0, 8, 5], [1.0, 2.5], [7.0, 2.5], occupancy=Occupancy(grid, res, np.zeros(2)))
    scenes = jittered(scene, 4)
    eps = navigate(scenes)
    for s, ep in zip(scenes, eps):
        check_navigator_episode(ep, s)
        traj = np.array(ep["trajectory"])
        in_pocket = (traj[:, 0] > 2.5) & (traj[:, 0] < 4.8) & (traj[:, 1] > 1.8) & (traj[:, 1] < 3.2)
        assert in_pocket.any() and traj[in_pocket, 0].max() > 4.0, "the plan through unknown space led in"
        if ep["success"]:   # out of the pocket again: round its walls, after a re-plan
            assert ep["replans"] >= 1
            assert ep["path_length"] > np.linalg.norm(scene.goal - scene.start) + 2.0   # in and out again
    # which runs arrive is chaotic; most must (8 of 8 did), not ended stuck or in a collision as it turns
    assert sum(ep["success"] for ep in eps) >= 3, [ep["termination"] for ep in eps]


def test_the_termination_rules_are_checked_in_the_e3_order():
    """One function decides every method's ending: a step that is numerical and in contact ends
    'numerical'; contact beats arrival; arrival beats stuck and the time limit; '' goes on."""
    from grlsnam.navigation.episode import ENDINGS, termination_reason

    assert ENDINGS == ("numerical", "collision", "success", "stuck", "timeout")
    got = termination_reason([True, False, False, False, False, False],
                             [True, True, False, False, False, False],
                             [True, True, True, False, False, False],
                             [True, True, True, True, False, False],
                             [True, True, True, True, True, False])
    assert got.tolist() == ["numerical", "collision", "success", "stuck", "timeout", ""]
    assert str(termination_reason(False, True, True, False, np.True_)) == "collision"   # scalars


def test_the_logged_goal_force_is_the_one_the_step_applied():
    """In open space the centre force is the goal force alone: the log's f_barrier (centre force
    minus logged goal force) is zero at every step, while beta adapts (a log that paired the
    adapted beta with the step's start state would show the change as a barrier force)."""
    scene = Scene("open", [0, 0, 8, 4], [1.5, 2.0], [6.5, 2.0], np.zeros((0, 3)))   # walls beyond d_hat
    ep = navigate([scene], NavigatorConfig(t_max=60))[0]
    log = ep["log"]
    assert np.ptp(log["beta"]) > 1e-3, "the adaptation moved beta"
    assert max(log["f_goal"]) > 0.5 and max(log["f_barrier"]) < 1e-5


def test_a_batch_bar_counts_episodes_with_its_total_from_the_start(capsys):
    """The dataset's navigator batch showed a step bar whose total jumped from the step limit to the
    steps taken (3,075 -> 886): a batch's bar counts its episodes, total B from the first render."""
    import re

    from grlsnam.navigation.navigator import navigate
    from grlsnam.world.scene import Scene

    scenes = [Scene(f"s{i}", [0, 0, 6, 3], [0.6, 1.5], [5.4, 1.5], np.array([[3.0, 0.3, 0.3]])) for i in range(2)]
    navigate(scenes, NavigatorConfig(t_max=15), progress=True, desc="probe")
    renders = [r for r in capsys.readouterr().err.replace("\r", "\n").splitlines() if r.startswith("probe")]
    totals = {m.group(1) for r in renders for m in [re.search(r"\| *\d+/(\d+) ", r)] if m}
    assert renders and totals == {"2"}, renders
    assert "2/2" in renders[-1] and "timeout: 2" in renders[-1]


def test_a_squeezed_start_starts_small_and_never_enters_the_sensed_map():
    """paper-e1 scenes where the ring does not fit at rest: it starts at the scene's start_scale
    (the log's first scale), and no step of any of them enters the sensed map."""
    scenes = [s for s in family_scenes("train", 8, ["paper-e1"], start=5000) if s.start_scale < 1.0][:3]
    assert scenes
    cfg = NavigatorConfig(t_max=120)
    for scene, ep in zip(scenes, navigate(scenes, cfg)):
        assert ep["log"]["scale"][0] == pytest.approx(scene.start_scale, abs=0.02)
        assert ep["sensed_penetrations"] == 0 and ep["termination"] != "collision"
        check_navigator_episode(ep, scene, cfg)
