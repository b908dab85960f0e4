"""Issue 32's first hour with ``grlsnam/StageNav-v0``: ``is_success`` for SB3's callbacks, an
``rgb_array`` render, the observation's index table, scenes given as JSON files."""

import json
import re
import warnings
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from grlsnam.envs import ENV_ID, EnvConfig, ScenePool, StageNavEnv
from grlsnam.errors import GrlsnamInputError
from grlsnam.navigation.local_loop import LocalConfig
from grlsnam.world.families import family_scenes
from grlsnam.world.scene import Scene

DOC = Path(__file__).resolve().parent.parent / "docs" / "deep-rl.md"


def open_room(goal=(3.0, 1.5), obstacles=np.zeros((0, 3)), name="open"):
    return Scene(name, [0, 0, 6, 3], [0.5, 1.5], list(goal), obstacles)


def drive(env, action, limit=400):
    for _ in range(limit):
        obs, r, term, trunc, info = env.step(np.asarray(action, dtype=np.float32))
        if term or trunc:
            return info
    raise AssertionError("episode did not end")


# ---------------------------------------------------------------- 1. is_success
def test_the_last_step_of_an_episode_says_is_success_as_its_record():
    env = gym.make(ENV_ID, scenes=[open_room()], control="kin")
    env.reset(seed=0)
    info = drive(env, [1.0, 0.0])          # straight at a goal on its line: success
    assert info["is_success"] is True and info["episode_record"]["success"] is True
    env = gym.make(ENV_ID, scenes=[open_room(goal=(5.5, 1.5))], config=EnvConfig(local=LocalConfig(t_max=40)))
    env.reset(seed=0)
    info = drive(env, [0.3, 0.3])          # 40 steps cannot cover 5 m: a timeout, no success
    assert info["termination"] == "timeout" and info["is_success"] is False
    assert info["episode_record"]["success"] is False


def test_sb3_eval_callback_counts_the_single_env_successes():
    """SB3's EvalCallback reads ``info["is_success"]`` at an episode's end (its success rate)."""
    from stable_baselines3 import PPO
    from stable_baselines3.common.callbacks import EvalCallback
    from stable_baselines3.common.monitor import Monitor
    from stable_baselines3.common.vec_env import DummyVecEnv

    cfg = EnvConfig(local=LocalConfig(t_max=30))
    make = lambda: Monitor(gym.make(ENV_ID, scenes=[open_room(goal=(5.5, 1.5))], config=cfg))  # noqa: E731
    model = PPO("MlpPolicy", DummyVecEnv([make]), n_steps=16, batch_size=16, seed=0, device="cpu")
    callback = EvalCallback(DummyVecEnv([make]), n_eval_episodes=2, eval_freq=16, verbose=0)
    model.learn(16, callback=callback)
    assert callback._is_success_buffer == [False, False]   # both time out; empty if the key is missing


# ---------------------------------------------------------------- 2. render
@pytest.mark.parametrize("control", ["kin", "coeff"])
def test_rgb_array_render_passes_the_gymnasium_checker(control):
    scenes = family_scenes("train", 2)
    env = gym.make(ENV_ID, scenes=scenes, control=control, render_mode="rgb_array")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env.unwrapped)            # with the render checks, for every declared mode
    said = [str(w.message) for w in caught if "gymnasium" in w.filename or "render" in str(w.message).lower()]
    assert said == []
    assert env.unwrapped.metadata["render_modes"] == ["rgb_array"] and env.unwrapped.metadata["render_fps"] > 0


def _pixels_near(frame, rgb, tol=30):
    return np.all(np.abs(frame.astype(int) - np.array(rgb)) <= tol, axis=-1)


def test_render_draws_the_current_state():
    """The frame shows the body where it is (it moves with the robot), the goal, and what the robot
    has sensed (the belief map's circles in orange)."""
    circle = np.array([[1.0, 2.25, 0.2]])   # in the first sensing window (0.85 m about the start)
    env = StageNavEnv([open_room(obstacles=circle)], control="kin", render_mode="rgb_array")
    env.reset(seed=0)
    first = env.render()
    assert first.shape == (360, 480, 3) and first.dtype == np.uint8
    body = (128, 198, 128)                  # tab:green at alpha 0.6 over white
    x0 = np.nonzero(_pixels_near(first, body))[1].mean()
    assert _pixels_near(first, (214, 39, 40), 20).sum() > 20      # the goal star (tab:red)
    assert len(env.core.beliefs[0].known) == 1
    assert _pixels_near(first, (255, 127, 14), 40).sum() > 20     # the sensed circle's outline (tab:orange)
    for _ in range(8):
        env.step(np.array([1.0, 0.0], dtype=np.float32))
    later = env.render()
    x1 = np.nonzero(_pixels_near(later, body))[1].mean()
    moved = env.core.body.x[0, 0] - 0.5
    px_per_m = 480 / 6.2 * 0.96           # the axes' width over the bounds (+0.1 m each side)
    assert x1 - x0 == pytest.approx(moved * px_per_m, rel=0.25) and moved > 0.3


def test_render_mode_errors_and_no_mode():
    with pytest.raises(GrlsnamInputError, match=r"render_mode: unknown render mode.*'human'"):
        StageNavEnv([open_room()], render_mode="human")
    env = StageNavEnv([open_room()])
    env.reset(seed=0)
    assert env.render() is None
    env = StageNavEnv([open_room()], render_mode="rgb_array")
    with pytest.raises(RuntimeError, match="reset"):
        env.render()


# ---------------------------------------------------------------- 3. observation layout
@pytest.mark.parametrize("max_tokens", [1, 8, 16])
def test_observation_layout_covers_every_index_once(max_tokens):
    from grlsnam.envs.observation import obs_dim, observation_layout, observation_names

    rows = observation_layout(max_tokens)
    covered = np.zeros(obs_dim(max_tokens), dtype=int)
    for start, stop, name, meaning in rows:
        assert stop > start and name and meaning
        covered[start:stop] += 1
    assert covered.tolist() == [1] * obs_dim(max_tokens)
    assert [r[0] for r in rows] == sorted(r[0] for r in rows)
    names = observation_names(max_tokens)
    assert len(names) == len(set(names)) == obs_dim(max_tokens)


def test_observation_layout_names_the_values_the_env_writes():
    from grlsnam.envs.observation import observation_names

    wall_near = Scene("wall", [0, 0, 6, 3], [0.5, 1.0], [3.0, 1.0], np.array([[1.4, 1.0, 0.2], [2.3, 2.2, 0.3]]))
    env = StageNavEnv([wall_near], config=EnvConfig(control="kin", max_tokens=8))
    obs, _ = env.reset(seed=0)
    names = observation_names(8)
    at = {n: float(obs[i]) for i, n in enumerate(names)}
    g = wall_near.goal - wall_near.start
    assert at["goal.dx"] == pytest.approx(g[0], abs=1e-5) and at["goal.dy"] == pytest.approx(g[1], abs=1e-5)
    assert at["goal.distance"] == pytest.approx(np.linalg.norm(g), abs=1e-5)
    w = env.core.waypoint[0] - wall_near.start
    assert at["waypoint.distance"] == pytest.approx(np.linalg.norm(w), abs=1e-5)
    assert at["robot.scale"] == 1.0 and at["robot.vx"] == 0.0
    present = [k for k in range(8) if at[f"mask[{k}]"] == 1.0]
    assert present == list(range(len(present))) and len(present) >= 2
    types = [at[f"obstacle[{k}].type"] for k in present]
    assert types == sorted(types, reverse=True)          # walls (1) first, then circles (0)
    circles = [k for k in present if at[f"obstacle[{k}].type"] == 0.0]
    first = circles[0]                                   # the nearest sensed circle: (1.4, 1.0), r 0.2
    assert at[f"obstacle[{first}].dx"] == pytest.approx(0.9, abs=0.05)
    assert at[f"obstacle[{first}].radius"] == pytest.approx(0.2, abs=0.05)
    assert at[f"obstacle[{first}].distance"] == pytest.approx(0.7, abs=0.08)
    assert all(at[f"obstacle[{k}].dx"] == 0.0 for k in range(len(present), 8))   # padding


def test_the_docs_observation_table_is_the_layout():
    from grlsnam.envs.observation import observation_table

    text = DOC.read_text()
    m = re.search(r"<!-- observation-layout.*?-->\n(.*?)\n<!-- /observation-layout -->", text, re.S)
    assert m, "docs/deep-rl.md has no generated observation table"
    assert m.group(1).strip() == observation_table(16).strip()
    assert "107 floats" in text and len(observation_table(16).splitlines()) > 20


# ---------------------------------------------------------------- 4. scenes as JSON files
def test_scenes_may_be_json_paths(tmp_path):
    a, b = open_room(name="a"), open_room(goal=(4.0, 1.0), name="b")
    pa, pb = a.save(tmp_path / "a.json"), b.save(tmp_path / "b.json")
    env = StageNavEnv([str(pa), pb, a], control="kin")
    names = []
    for _ in range(3):
        env.reset()
        names.append(env.core.scenes[0].name)
        np.testing.assert_array_equal(env.core.scenes[0].goal, {"a": a, "b": b}[names[-1]].goal)
    assert names == ["a", "b", "a"]
    env = gym.make(ENV_ID, scenes=[pb])
    env.reset(seed=0)
    assert env.unwrapped.core.scenes[0].name == "b"
    assert [s.name for s in StageNavEnv(str(pa)).pool.scenes] == ["a"]   # one path: a list of one


def test_bad_scenes_are_one_line_errors_naming_the_entry(tmp_path):
    good = open_room()
    bad_json = tmp_path / "bad.json"
    bad_json.write_text(json.dumps({"format": "grlsnam-scene/1", "name": "x"}))
    for scenes, field, said in (([None], "scenes[0]", "must be a Scene or the path"),
                                ([], "scenes", "empty"),
                                ([good, tmp_path / "missing.json"], "scenes[1]", "no such scene file"),
                                ([good, 42], "scenes[1]", "must be a Scene"),
                                ([tmp_path], "scenes[0]", "folder"),
                                ([bad_json], "scenes[0]", ""),
                                (7, "scenes", "list")):
        with pytest.raises(GrlsnamInputError) as err:
            StageNavEnv(scenes)
        assert err.value.field == field and said in err.value.reason, (scenes, str(err.value))
        assert "\n" not in str(err.value)
    with pytest.raises(GrlsnamInputError, match=r"scenes\[0\]"):
        ScenePool([None])
