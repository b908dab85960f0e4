"""grlsnam train-rl: config checks, a short run per algorithm, resume, the policy as a method."""

import csv
import json

import numpy as np
import pytest

from grlsnam.methods import EpisodeSettings, run_method
from grlsnam.baselines.deep_rl import RL_METHODS, load_policy
from grlsnam.cli import main
from grlsnam.envs import CONTROLS
from grlsnam.baselines import deep_rl
from grlsnam.errors import GrlsnamInputError
from grlsnam.world.families import family_scenes
from training.rl.train_rl import default_config, load_config, train_rl, validate_config


def tiny(algo, total=256):
    cfg = load_config(default_config(algo))
    cfg.update(total_timesteps=total, n_envs=2, checkpoint_every=128)
    cfg["eval"].update(n=2, every=128)
    cfg["scenes"].update(n=4)
    cfg["env"]["t_max"] = 200
    if algo in ("ppo", "trpo"):
        cfg["algo_kwargs"].update(n_steps=64, batch_size=64)
    else:
        cfg["algo_kwargs"].update(learning_starts=64, batch_size=32, buffer_size=2000)
    return cfg


def test_every_method_has_an_algorithm_and_control():
    assert set(deep_rl.CONTROLS) == set(CONTROLS)
    assert len(RL_METHODS) == 15 and "sac-dyn-point" in RL_METHODS and "ppo-coeff" in RL_METHODS and "trpo-kin" in RL_METHODS


@pytest.mark.parametrize("algo,control", [("ppo", "kin"), ("sac", "dyn"), ("trpo", "coeff")])
def test_short_run_writes_policy_curve_and_record(algo, control, tmp_path):
    out = tmp_path / f"{algo}-{control}"
    summary = train_rl(algo, control, tiny(algo), out, progress=False)
    assert summary["timesteps"] >= 256
    for f in ("best.zip", "best.json", "state.json", "learning_curve.csv", "learning_curve.png"):
        assert (out / f).is_file(), f
    state = json.loads((out / "state.json").read_text())
    assert all((out / name).is_file() for name in state["files"].values())   # the checkpoint the state names
    assert ("replay" in state["files"]) == (algo == "sac")
    rec = json.loads((out / "best.json").read_text())
    assert rec["env"]["control"] == control and rec["algo"] == algo and rec["curve"]
    rows = list(csv.DictReader(open(out / "learning_curve.csv")))
    assert [int(r["timesteps"]) for r in rows] == [r["timesteps"] for r in rec["curve"]]
    # the policy drives an episode as a method, with the episode fields every method writes
    scene = family_scenes("test-id", 1)[0]
    ep = run_method(f"{algo}-{control}", scene, seed=0,
                    settings=EpisodeSettings(params={"checkpoint": str(out / "best.zip")}))
    assert ep["method"] == f"{algo}-{control}" and ep["steps"] > 0
    assert {"success", "termination", "min_clearance", "mapping_ratio", "spl_straight"} <= set(ep)
    from tests.episodes import check_ending

    check_ending(ep, scene)   # however it ends, the record is that of its own trajectory


@pytest.mark.parametrize("algo,control", [("ppo", "kin"), ("sac", "coeff"), ("trpo", "dyn")])
def test_resume_continues_the_run(algo, control, tmp_path):
    out = tmp_path / algo
    first = train_rl(algo, control, tiny(algo, 256), out, progress=False)
    assert first["timesteps"] == 256
    kept = json.loads((out / "state.json").read_text())["rows"]
    # a kill between the files of a later checkpoint, or after a later best: files the state does not name
    (out / "checkpoint-384.zip").write_bytes(b"half")
    (out / "best-384.zip").write_bytes(b"half")
    resumed = train_rl(algo, control, tiny(algo, 512), out, resume=True, progress=False)
    assert resumed["timesteps"] == 512
    state = json.loads((out / "state.json").read_text())
    assert [r["timesteps"] for r in state["rows"]] == [0, 128, 256, 384, 512]   # 0: the untrained policy
    assert state["rows"][:3] == kept            # the first run's evaluations are kept, not run again
    assert (out / "sb3_log" / "resumed-256" / "progress.csv").is_file()
    assert sorted(p.name for p in out.glob("checkpoint-*.zip")) == ["checkpoint-512.zip"]
    assert not (out / "best-384.zip").exists() or state["best"]["file"] == "best-384.zip"
    rows = list(csv.DictReader(open(out / "learning_curve.csv")))
    assert len(rows) == 5
    if algo == "sac":   # the replay buffer travels with the checkpoint
        assert sorted(p.name for p in out.glob("replay-*.pkl")) == ["replay-512.pkl"]
    other_algo = "ppo" if algo != "ppo" else "sac"
    with pytest.raises(GrlsnamInputError, match=f"{other_algo}-{control}"):
        train_rl(other_algo, control, tiny(other_algo, 512), out, resume=True, progress=False)
    other = tiny(algo, 512)
    other["seed"] = 1
    with pytest.raises(GrlsnamInputError, match="another config"):
        train_rl(algo, control, other, out, resume=True, progress=False)


def test_unknown_algorithm_argument_is_refused_before_anything_is_written(tmp_path):
    cfg = tiny("sac")
    cfg["algo_kwargs"]["n_epochs"] = 5          # a PPO argument
    with pytest.raises(GrlsnamInputError, match="algo_kwargs.n_epochs"):
        train_rl("sac", "kin", cfg, tmp_path / "o", progress=False)
    assert not (tmp_path / "o").exists()


def test_config_errors_name_the_field():
    cfg = tiny("ppo")
    for key, value, match in (("n_envs", 0, "n_envs"), ("total_timesteps", 1.5, "total_timesteps"),
                              ("bogus", 1, "bogus"), ("algo_kwargs", [], "algo_kwargs")):
        bad = json.loads(json.dumps(cfg))
        bad[key] = value
        with pytest.raises(GrlsnamInputError, match=match):
            validate_config(bad)
    overlap = json.loads(json.dumps(cfg))
    overlap["eval"]["start"] = 1
    with pytest.raises(GrlsnamInputError, match="overlap"):
        validate_config(overlap)


def test_cli_bad_input_exits_2(tmp_path, capsys):
    cfg = tmp_path / "bad.json"
    cfg.write_text(json.dumps({**tiny("ppo"), "n_envs": -1}))
    assert main(["train-rl", "--algo", "ppo", "--control", "kin", "--config", str(cfg), "--out", str(tmp_path / "o")]) == 2
    assert "n_envs" in capsys.readouterr().err and not (tmp_path / "o").exists()
    scene_args = ["--generator", "gates", "--seed", "0"]
    assert main(["navigate", *scene_args, "--method", "ppo-kin", "--rl-checkpoint", str(tmp_path / "none.zip"),
                 "--out", str(tmp_path / "nav"), "--quiet"]) == 2
    junk = tmp_path / "junk.zip"
    junk.write_bytes(b"not a zip")
    with pytest.raises(GrlsnamInputError, match="not a PPO policy"):
        load_policy("ppo-kin", junk)
    # another algorithm's policy: its record says so; without the record, its policy class does
    # (SAC loaded a PPO zip and failed mid-episode; TRPO ran a PPO policy under its own name)
    import shutil

    from grlsnam.baselines.deep_rl import CHECKPOINT_DIR

    for method, other, said in (("sac-kin", "ppo-kin", "trained with PPO, not SAC"),
                                ("trpo-kin", "ppo-kin", "trained with PPO, not TRPO"),
                                ("ppo-kin", "sac-kin", "trained with SAC, not PPO")):
        with pytest.raises(GrlsnamInputError, match=said):
            load_policy(method, CHECKPOINT_DIR / f"{other}.zip")
    shutil.copy(CHECKPOINT_DIR / "ppo-kin.zip", tmp_path / "bare.zip")
    with pytest.raises(GrlsnamInputError, match="not a SAC policy"):
        load_policy("sac-kin", tmp_path / "bare.zip")
    with pytest.raises(GrlsnamInputError, match="not a TRPO policy"):   # the same policy class as PPO's
        load_policy("trpo-kin", tmp_path / "bare.zip")
    shutil.copy(CHECKPOINT_DIR / "trpo-kin.zip", tmp_path / "bare.zip")
    with pytest.raises(GrlsnamInputError, match="not a PPO policy"):
        load_policy("ppo-kin", tmp_path / "bare.zip")
    load_policy("trpo-kin", tmp_path / "bare.zip")   # its own algorithm loads


def test_ppo_learns_to_approach_the_goal_on_held_out_scenes():
    """A learned component must show that it learned: 4k env-steps of PPO on open train rooms take
    the final distance to the goal on held-out rooms from where the untrained policy stands (it
    does not move: stuck) to under half of it."""
    from stable_baselines3 import PPO
    from stable_baselines3.common.logger import Logger

    from grlsnam.baselines.deep_rl import rollout_policy
    from grlsnam.navigation.local_loop import LocalConfig
    from grlsnam.envs import EnvConfig
    from grlsnam.envs.vec_env import StageNavVecEnv
    from grlsnam.world.scene import Scene

    def room(i):
        g = np.random.default_rng(i)
        return Scene(f"room{i}", [0, 0, 5, 3], [0.6, g.uniform(0.8, 2.2)], [g.uniform(3.0, 4.4), g.uniform(0.8, 2.2)],
                     np.zeros((0, 3)))

    train, held = [room(i) for i in range(20)], [room(100 + i) for i in range(6)]
    cfg = EnvConfig(control="kin", local=LocalConfig(t_max=300))
    model = PPO("MlpPolicy", StageNavVecEnv(train, cfg, n_envs=4, seed=0), n_steps=128, batch_size=128, n_epochs=5,
                seed=0, device="cpu", policy_kwargs={"net_arch": [32, 32]})

    def final_distance():
        recs = rollout_policy(model, held, cfg, range(len(held)), "ppo-kin")
        return np.mean([np.linalg.norm(np.array(r["trajectory"][-1]) - s.goal) for r, s in zip(recs, held)])

    before = final_distance()
    model.set_logger(Logger(None, []))   # no log: SB3's default writes an empty SB3-<date> folder into /tmp
    model.learn(4096)
    assert final_distance() < 0.5 * before


def test_ctrl_c_checkpoints_and_resume_continues(tmp_path):
    """SIGINT in the middle of training: exit 130, a whole checkpoint on disk, the resume command
    printed; --resume then finishes the run from that checkpoint."""
    import signal
    import subprocess
    import sys
    import time

    cfg = tiny("ppo", 100_000)
    cfg["checkpoint_every"] = 10**6   # the only checkpoint mid-run is the one Ctrl-C writes
    path = tmp_path / "c.json"
    path.write_text(json.dumps(cfg))
    out = tmp_path / "run"
    cmd = [sys.executable, "-m", "grlsnam", "train-rl", "--algo", "ppo", "--control", "kin", "--config", str(path),
           "--out", str(out), "--quiet"]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    t0 = time.time()
    while time.time() - t0 < 240 and not (out / "learning_curve.csv").exists():
        time.sleep(0.2)
    time.sleep(2.0)   # training is under way
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err
    # the printed command is the one run, --config and all, plus --resume (it used to drop the config)
    said = [line for line in err.splitlines() if "continue with:" in line]
    assert len(said) == 1 and said[0].endswith("continue with: grlsnam " + " ".join(cmd[3:]) + " --resume"), err
    state = json.loads((out / "state.json").read_text())
    done = state["timesteps"]
    assert 0 < done < 100_000 and (out / state["files"]["model"]).is_file()
    cfg["total_timesteps"] = done + 256
    path.write_text(json.dumps(cfg))
    again = subprocess.run(cmd + ["--resume"], capture_output=True, text=True, timeout=240)
    assert again.returncode == 0, again.stderr
    final = json.loads((out / "state.json").read_text())
    assert final["timesteps"] >= done + 256 and final["rows"][: len(state["rows"])] == state["rows"]


def test_ctrl_c_stops_a_pool_sweep_and_each_running_run_checkpoints(tmp_path):
    """SIGINT to sweep-rl on the process pool: exit 130 with the command that continues, every run
    that was training has saved a checkpoint of its own, and the run still queued never starts
    (its workers ignore SIGINT: the pool waited for each run to finish its 100k steps, then started
    the queued one)."""
    import signal
    import subprocess
    import sys
    import time

    cfg = tiny("ppo", 100_000)
    cfg["checkpoint_every"] = 10**6   # the only checkpoint mid-run is the one the interrupt writes
    path = tmp_path / "c.json"
    path.write_text(json.dumps(cfg))
    out = tmp_path / "sweep"
    cmd = [sys.executable, "-m", "grlsnam", "sweep-rl", "--algos", "ppo", "--controls", "kin", "--seeds", "0", "1", "2",
           "--config", str(path), "--out", str(out), "--workers", "2"]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    runs = [out / "ppo-kin-s0", out / "ppo-kin-s1"]
    t0 = time.time()
    while time.time() - t0 < 240 and not all((r / "learning_curve.csv").exists() for r in runs):
        time.sleep(0.2)
    time.sleep(2.0)   # both are training
    proc.send_signal(signal.SIGINT)
    try:
        _, err = proc.communicate(timeout=150)   # a hang guard, not a timing assertion
    finally:
        proc.kill()
    assert proc.returncode == 130, err
    said = [line for line in err.splitlines() if line.startswith("grlsnam:")]
    assert len(said) == 1 and said[0].endswith("continue with: grlsnam " + " ".join(cmd[3:])), err
    for r in runs:
        state = json.loads((r / "state.json").read_text())
        assert 0 < state["timesteps"] < 100_000 and (r / state["files"]["model"]).is_file(), r
    assert not (out / "ppo-kin-s2").exists(), "the queued run started after the interrupt"


# ---------------------------------------------------------------- issue 32: format first, TensorBoard
@pytest.mark.parametrize("fmt", ["grlsnam-rl/2", None, "missing"])
def test_a_config_of_another_format_is_refused_by_its_format(fmt, tmp_path, capsys):
    """Another version's config (with a key only that version has) is refused by its format, not by
    its new key; one line, nothing written."""
    cfg = dict(tiny("ppo"), policy_schedule="cosine")
    if fmt == "missing":
        del cfg["format"]
    else:
        cfg["format"] = fmt
    with pytest.raises(GrlsnamInputError) as err:
        validate_config(cfg)
    assert err.value.field == "format" and "grlsnam-rl/1" in err.value.reason
    path = tmp_path / "c.json"
    path.write_text(json.dumps(cfg))
    assert main(["train-rl", "--algo", "ppo", "--control", "kin", "--config", str(path), "--out", str(tmp_path / "o"),
                 "--quiet"]) == 2
    said = capsys.readouterr().err.strip().splitlines()
    assert len(said) == 1 and said[0].startswith("grlsnam: error: format:") and not (tmp_path / "o").exists()


def test_tensorboard_log_is_checked_before_any_work(tmp_path, monkeypatch):
    from stable_baselines3.common import logger as sb3_logger

    for bad in (5, "", ["tb"]):
        with pytest.raises(GrlsnamInputError, match="tensorboard_log: must be a folder path"):
            validate_config(dict(tiny("ppo"), tensorboard_log=bad))
    validate_config(dict(tiny("ppo"), tensorboard_log=None))   # null: no TensorBoard
    monkeypatch.setattr(sb3_logger, "SummaryWriter", None)      # as without the package
    with pytest.raises(GrlsnamInputError,
                       match=r"^tensorboard_log: needs the tensorboard package: pip install 'grlsnam\[tensorboard\]'"):
        train_rl("ppo", "kin", dict(tiny("ppo"), tensorboard_log="tb"), tmp_path / "o", progress=False)
    assert not (tmp_path / "o").exists()


def test_tensorboard_log_gets_sb3_scalars_one_folder_per_run(tmp_path):
    """SB3's log goes to OUT/tb/ppo-kin_N: a resumed run continues its N (tensorboard_log may be
    added on --resume), a fresh run takes the next one."""
    pytest.importorskip("tensorboard")
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    def steps(folder, tag="time/fps"):
        acc = EventAccumulator(str(folder))
        acc.Reload()
        return [e.step for e in acc.Scalars(tag)]

    out = tmp_path / "run"
    train_rl("ppo", "kin", tiny("ppo", 256), out, progress=False)
    assert not (out / "tb").exists()
    train_rl("ppo", "kin", dict(tiny("ppo", 384), tensorboard_log="tb"), out, resume=True, progress=False)
    assert steps(out / "tb" / "ppo-kin_1") == [384]
    train_rl("ppo", "kin", dict(tiny("ppo", 256), tensorboard_log="tb"), out, progress=False)
    assert sorted(p.name for p in (out / "tb").iterdir()) == ["ppo-kin_1", "ppo-kin_2"]
    assert steps(out / "tb" / "ppo-kin_2") == [128, 256]
    assert steps(out / "tb" / "ppo-kin_2", "train/loss")[-1] == 256   # the losses too, not only the timing
