"""The deep-RL environment: Gymnasium/SB3 API, the navigator's sensing, stages and termination,
the controls' physics (the disc, the point robot and the ring), the batched VecEnv."""

from dataclasses import replace

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from stable_baselines3.common.env_checker import check_env as sb3_check_env

from grlsnam.baselines.local import run_local
from grlsnam.navigation.local_loop import LocalConfig
from grlsnam.baselines.potential_field import PotentialField
from grlsnam.baselines.sensed_world import SensedWorld
from grlsnam.coefficients import BOX, E2_DEFAULTS
from grlsnam.demo import doorway_scene
from grlsnam.envs import ENV_ID, EnvConfig, ScenePool, StageNavCore, StageNavEnv
from grlsnam.envs.bodies import action_from_coefficients, coefficients_from_action
from grlsnam.envs.vec_env import StageNavVecEnv
from grlsnam.errors import GrlsnamInputError
from grlsnam.world.families import family_scenes
from grlsnam.world.scene import Scene

from .episodes import check_ending, jittered


@pytest.fixture(scope="module")
def train_scenes():
    return family_scenes("train", 3)


@pytest.mark.parametrize("control", ["kin", "dyn", "coeff", "kin-point", "dyn-point"])
def test_passes_gymnasium_and_sb3_checkers(control, train_scenes):
    check_env(StageNavEnv(train_scenes, control=control), skip_render_check=True)
    sb3_check_env(StageNavEnv(train_scenes, control=control), warn=False)


def test_registered_with_gymnasium(train_scenes):
    env = gym.make(ENV_ID, scenes=train_scenes, control="dyn")
    obs, _ = env.reset(seed=0)
    assert env.action_space.shape == (2,) and obs.shape == env.observation_space.shape


@pytest.mark.parametrize("robot", ["disc", "point"])
def test_kin_env_is_the_local_baselines_loop(robot, train_scenes):
    """Driven with the potential field's commands one physics step per action, the kin env (the
    kin-point env) gives the local loop's episode of the disc (of the authors' point robot)
    exactly: same sensing, stages, waypoints, saturation, contacts and termination."""
    scene = train_scenes[0]
    loc = LocalConfig(t_max=400, robot=robot)
    ref = run_local(scene, PotentialField(), loc, seed=3)
    control = "kin" if robot == "disc" else "kin-point"
    core = StageNavCore(ScenePool([scene]), EnvConfig(control=control, action_repeat=1, local=loc))
    core.reset_slot(0, scene, seed=3)
    pf = PotentialField()
    pf.reset(scene, scene.robot.rest_radius if robot == "disc" else loc.point_margin)
    world = SensedWorld(core.beliefs[0])
    rec = None
    while rec is None:
        pf.stage = core.stages[0].stage
        u, _ = pf.control(core.body.x[0], core.body.v[0], core.waypoint[0], pf.stage.exit, world, scene.robot.dt)
        _, _, _, _, recs = core.step((u / loc.v_max)[None])
        rec = recs[0]
    assert rec["termination"] == ref["termination"] and rec["steps"] == ref["steps"]
    np.testing.assert_allclose(rec["trajectory"], ref["trajectory"], atol=1e-12)
    assert rec["mapping_ratio"] == pytest.approx(ref["mapping_ratio"])
    assert rec["min_clearance"] == pytest.approx(ref["min_clearance"])


def _drive(core, action_fn, limit=2000):
    obs = core.reset_slot(0, core.pool.get(0), seed=0)
    for _ in range(limit):
        obs, rew, term, trunc, recs = core.step(action_fn(obs)[None])
        if recs[0] is not None:
            return recs[0]
    raise AssertionError("episode did not end")


def test_collision_ends_with_penalty_and_success_with_bonus():
    open_scene = Scene("open", [0, 0, 6, 3], [0.5, 1.5], [3.0, 1.5], np.zeros((0, 3)))
    env = StageNavEnv([open_scene], control="kin")
    env.reset(seed=0)
    total = 0.0
    for _ in range(200):
        obs, r, term, trunc, info = env.step(np.array([1.0, 0.0]))
        total += r
        if term or trunc:
            break
    # open space, the goal on the line the disc drives along: it arrives, from any start on it
    assert info["termination"] == "success" and term and not trunc
    check_ending(info["episode_record"], open_scene)
    assert r > env.core.cfg.reward.success * 0.9      # the bonus arrives on the last step
    wall = doorway_scene(gap=0.3)                      # no way through: drive straight into the wall
    env = StageNavEnv([wall], control="kin")
    env.reset(seed=0)
    for _ in range(400):
        obs, r, term, trunc, info = env.step(np.array([1.0, 0.0]))
        if term or trunc:
            break
    assert info["termination"] == "collision" and r < -env.core.cfg.reward.collision * 0.9
    rec = info["episode_record"]
    check_ending(rec, wall)
    assert rec["collisions"] >= 1 and rec["min_clearance"] <= 0


def test_timeout_truncates_and_stuck_terminates():
    open_scene = Scene("open", [0, 0, 6, 3], [0.5, 1.5], [5.5, 1.5], np.zeros((0, 3)))
    cfg = EnvConfig(control="kin", local=LocalConfig(t_max=40))
    env = StageNavEnv([open_scene], config=cfg)
    env.reset(seed=0)
    for _ in range(100):
        _, _, term, trunc, info = env.step(np.array([0.3, 0.3]))
        if term or trunc:
            break
    # 40 steps cannot cover the 5 m, nor be stuck (a 50-step window), in open space: a timeout
    assert trunc and not term and info["termination"] == "timeout" and info["episode_record"]["steps"] == 40
    check_ending(info["episode_record"], open_scene, t_max=40)
    env = StageNavEnv([open_scene], control="kin")
    env.reset(seed=0)
    for _ in range(100):
        _, _, term, trunc, info = env.step(np.zeros(2))
        if term or trunc:
            break
    assert term and info["termination"] == "stuck"   # it never moves
    check_ending(info["episode_record"], open_scene)


def _follow_waypoint(core):
    """A scripted policy: full command towards the stage waypoint."""
    def act(_obs):
        w = core.waypoint[0] - core.body.x[0]
        return w / max(float(np.linalg.norm(w)), 1e-9)
    return act


@pytest.mark.parametrize("control", ["kin", "dyn"])
def test_point_controls_pass_the_gap_the_disc_cannot(control):
    """The paper's deep-RL robot: the same velocity (force) command on the point robot passes a
    0.5 m doorway that the disc of r_rest cannot enter; its plans keep the 0.105 m margin and its
    recorded clearance is the centre's, so a run through the gap's middle keeps about 0.25 m."""
    scene = doorway_scene()
    assert 0.5 < 2 * scene.robot.rest_radius
    ends = {}
    for c in (control, f"{control}-point"):
        ends[c] = []
        for s in jittered(scene, 3):
            core = StageNavCore(ScenePool([s]), EnvConfig(control=c))
            rec = _drive(core, _follow_waypoint(core), limit=600)
            keep = 0.105 if c.endswith("-point") else s.robot.rest_radius   # what its plans keep clear
            assert core.stages[0].rest_radius == core.stages[0].r_min == keep
            check_ending(rec, s)
            ends[c].append(rec)
    assert not any(r["success"] for r in ends[control]), [r["termination"] for r in ends[control]]
    points = ends[f"{control}-point"]
    assert sum(r["success"] for r in points) >= 2, [r["termination"] for r in points]
    # the point's clearance is measured from its centre: through a 0.5 m gap it keeps far more
    # than the margin, while the disc's boundary clearance at the wall is below it
    assert min(r["min_clearance"] for r in points if r["success"]) > 0.15
    assert max(r["min_clearance"] for r in ends[control]) < 0.105


def test_point_body_contacts_are_the_point_itself():
    from grlsnam.envs.bodies import DampedPoint, KinematicPoint

    scene = Scene("one", [0, 0, 4, 2], [0.5, 1.0], [3.5, 1.0], np.array([[2.0, 1.0, 0.3]]))
    for cls in (KinematicPoint, DampedPoint):
        body = cls(scene.robot, 2, 0.8, 2.0, point_margin=0.105)
        body.x[:] = [[2.0 - 0.35, 1.0], [2.0 - 0.25, 1.0]]   # 5 cm outside the circle, 5 cm inside
        clear, contact = body.true_clearance([scene, scene], np.array([True, True]))
        np.testing.assert_allclose(clear, [0.05, -0.05], atol=1e-12)
        assert contact.tolist() == [False, True]
        np.testing.assert_array_equal(body.clear_radius(), 0.105)
        np.testing.assert_array_equal(body.extent(), scene.robot.rest_radius)   # the disc's sensing window
        with pytest.raises(GrlsnamInputError, match="point_margin"):
            cls(scene.robot, 1, 0.8, 2.0, point_margin=0.0)


def test_dyn_terminal_speed_is_v_max():
    open_scene = Scene("open", [0, 0, 30, 3], [0.5, 1.5], [29.5, 1.5], np.zeros((0, 3)))
    core = StageNavCore(ScenePool([open_scene]), EnvConfig(control="dyn"))
    core.reset_slot(0, open_scene, seed=0)
    for _ in range(60):
        core.step(np.array([[1.0, 0.0]]))
    assert np.linalg.norm(core.body.v[0]) == pytest.approx(core.cfg.local.v_max, rel=0.02)
    # a damped mass: speed rises monotonically from rest under a constant force
    core.reset_slot(0, open_scene, seed=0)
    speeds = []
    for _ in range(10):
        core.step(np.array([[1.0, 0.0]]))
        speeds.append(np.linalg.norm(core.body.v[0]))
    assert np.all(np.diff(speeds) > 0)


def test_dyn_force_is_bounded_in_every_direction():
    """A diagonal (or out-of-box) action pushes no harder than a full one along an axis."""
    open_scene = Scene("open", [0, 0, 30, 30], [1.0, 1.0], [29.0, 29.0], np.zeros((0, 3)))
    core = StageNavCore(ScenePool([open_scene]), EnvConfig(control="dyn"))
    core.reset_slot(0, open_scene, seed=0)
    for _ in range(60):
        core.step(np.array([[3.0, 3.0]]))
    assert np.linalg.norm(core.body.v[0]) <= core.cfg.local.v_max * 1.001


def test_coeff_slots_keep_their_obstacles_when_another_grows_the_raster():
    """A larger scene in one slot rebuilds the raster stack: every other slot keeps its sensed
    circles (a ring must never run without its barriers until the next sensing step)."""
    small = Scene("small", [0, 0, 4, 3], [0.6, 1.5], [3.4, 1.5], np.array([[1.3, 1.5, 0.2]]))
    large = Scene("large", [0, 0, 12, 8], [0.6, 4.0], [11.0, 4.0], np.array([[1.3, 4.0, 0.2]]))
    core = StageNavCore(ScenePool([small, large]), EnvConfig(control="coeff"), batch=2)
    core.reset_slot(0, small, seed=0)
    core.reset_slot(1, small, seed=0)
    before = core.body.world.obs_count.numpy().copy()
    assert before[0] == 1
    centres = core.body.world.obs_center.numpy()[0].copy()
    state = core.body.sim.state.center.numpy()[0].copy()
    core.reset_slot(1, large, seed=0)       # grows the raster stack
    assert core.body.world.obs_count.numpy()[0] == before[0]
    np.testing.assert_array_equal(core.body.world.obs_center.numpy()[0], centres)
    np.testing.assert_array_equal(core.body.sim.state.center.numpy()[0], state)
    core.step(np.zeros((2, 5)))             # and the rebuilt simulator steps both
    assert np.all(np.isfinite(core.body.x))


def test_coefficient_actions_span_the_adaptation_box():
    lo = coefficients_from_action(-np.ones(5))
    hi = coefficients_from_action(np.ones(5))
    for name, (a, b) in BOX.items():
        assert lo[name] == pytest.approx(a) and hi[name] == pytest.approx(b)
    back = coefficients_from_action(action_from_coefficients(**E2_DEFAULTS))
    for name, v in E2_DEFAULTS.items():
        assert back[name] == pytest.approx(v)
    nan = coefficients_from_action(np.full(5, np.nan))   # no NaN reaches the physics
    assert all(np.isfinite(v) for v in nan.values())


def test_coeff_env_runs_the_ring_physics(train_scenes):
    """The E.2 constants as actions drive the Warp ring (it deforms: scale changes) towards the
    goal; a stronger goal weight beta moves it further in the same time."""
    scene = train_scenes[0]
    dist = {}
    for beta in (1.0, 4.0):
        core = StageNavCore(ScenePool([scene]), EnvConfig(control="coeff"))
        core.reset_slot(0, scene, seed=0)
        a = action_from_coefficients(**{**E2_DEFAULTS, "beta": beta})
        for _ in range(10):
            core.step(a[None])
        dist[beta] = np.linalg.norm(core.body.x[0] - scene.start)
        assert np.all(np.isfinite(core.body.x))
    assert dist[4.0] > dist[1.0] > 0.05
    rec = _drive(StageNavCore(ScenePool([scene]), EnvConfig(control="coeff")), lambda o: action_from_coefficients(**E2_DEFAULTS))
    assert rec["min_scale"] < 1.0 and rec["steps"] > 0


def test_observation_holds_sensed_tokens_only(train_scenes):
    scene = train_scenes[1]
    core = StageNavCore(ScenePool([scene]), EnvConfig(control="kin", max_tokens=8))
    obs = core.reset_slot(0, scene, seed=0)
    mask = obs[8 * 5: 8 * 6]
    n_known = len(core.beliefs[0].near(scene.start, core.cfg.token_radius))
    walls = int(np.sum(obs[: 8 * 5].reshape(8, 5)[:, 4] == 1.0) * (mask.sum() > 0))
    assert mask.sum() == min(8, n_known + walls)
    g = scene.goal - scene.start
    np.testing.assert_allclose(obs[-3:], np.clip([g[0], g[1], np.linalg.norm(g)], -10, 10), atol=1e-5)


def test_same_seed_same_episode(train_scenes):
    def run(seed):
        env = StageNavEnv(train_scenes, control="dyn")
        env.reset(seed=seed)
        rng = np.random.default_rng(seed)
        out = []
        for _ in range(30):
            o, r, te, tr, _ = env.step(rng.uniform(-1, 1, 2))
            out.append(r)
            if te or tr:
                break
        return np.array(out), o
    a, b = run(5), run(5)
    np.testing.assert_array_equal(a[0], b[0])
    np.testing.assert_array_equal(a[1], b[1])


@pytest.mark.parametrize("control", ["kin", "coeff"])
def test_vec_env_matches_single_envs(control, train_scenes):
    """n slots of the batched VecEnv give the same episodes as n separate cores (slot b sees the
    same scene and seed), and an ended slot resets with a terminal observation."""
    cfg = EnvConfig(control=control, local=LocalConfig(t_max=60))
    vec = StageNavVecEnv(train_scenes, cfg, n_envs=3)
    vec.reset()
    singles = []
    for b in range(3):
        core = StageNavCore(ScenePool([train_scenes[b]]), cfg)
        core.reset_slot(0, vec.core.scenes[b], seed=int(vec.core.seeds[b]))
        singles.append(core)
    rng = np.random.default_rng(0)
    ended = 0
    for _ in range(15):
        act = rng.uniform(-1, 1, (3, vec.core.action_dim))
        obs, rew, dones, infos = vec.step(act)
        for b, core in enumerate(singles):
            if core.live[0]:
                o, r, _, _, _ = core.step(act[b][None])
                np.testing.assert_allclose(rew[b], r[0], rtol=1e-5, atol=1e-5)
                if not dones[b]:
                    np.testing.assert_allclose(obs[b], o[0], rtol=1e-5, atol=1e-5)
                else:
                    np.testing.assert_allclose(infos[b]["terminal_observation"], o[0], rtol=1e-5, atol=1e-5)
                    ended += 1
    assert ended >= 1      # t_max = 60 steps = 12 decisions: every episode ended at least once


def test_bad_config_is_one_clear_error():
    with pytest.raises(GrlsnamInputError, match="control"):
        EnvConfig(control="teleport")
    with pytest.raises(GrlsnamInputError, match="action_repeat"):
        EnvConfig(action_repeat=0)
    with pytest.raises(GrlsnamInputError, match="reward.collision"):
        EnvConfig(reward=replace(EnvConfig().reward, collision=-1.0))


@pytest.mark.parametrize("control", ["kin", "dyn", "coeff"])
def test_an_action_outside_the_box_counts_as_its_clipped_value(control, train_scenes):
    """A far-out action moves the robot and is rewarded exactly as its value clipped to [-1, 1]
    when both command the same motion (the smoothness term used the raw action: -249.7 against
    0.16 for the same motion)."""
    def first_step(action):
        env = StageNavEnv(train_scenes, control=control)
        env.reset(seed=3)
        return env.step(np.asarray(action, dtype=np.float32))

    dim = StageNavEnv(train_scenes, control=control).action_space.shape[0]
    outside = np.linspace(-1.0, 1.0, dim) * 50.0   # along a diagonal of the box: the same direction when clipped
    inside = np.clip(outside, -1.0, 1.0)
    a, b = first_step(inside), first_step(outside)
    np.testing.assert_array_equal(a[0], b[0])
    assert a[1] == b[1] and a[2:4] == b[2:4]


def test_misuse_of_step_is_a_clear_error(train_scenes):
    env = StageNavEnv(train_scenes, control="kin")
    with pytest.raises(RuntimeError, match="reset"):
        env.step(np.zeros(2, dtype=np.float32))
    env.reset(seed=0)
    with pytest.raises(ValueError, match="1 x 2 values expected"):
        env.step(np.zeros(3, dtype=np.float32))
