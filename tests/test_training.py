"""Meta-policy training (Algorithm 2): the teacher, the dataset, the loop, resume and refusals."""

import copy
import csv
import json
import subprocess
import sys

import numpy as np
import pytest
import torch
import warp as wp

from grlsnam import physics as ph
from grlsnam.coefficients import from_unconstrained, to_unconstrained
from grlsnam.errors import GrlsnamInputError
from grlsnam.world.families import family_scenes
from grlsnam.navigation.navigator import Navigator, NavigatorConfig
from grlsnam.navigation.sensing import SensingNoise
from training import dataset as ds
from training.train import load_config, train, validate_config

FAST_TEACHER = {"iterations": 8, "horizon": 30}
CONFIG = {"format": "grlsnam-train/2",
          "dataset": {"n_scenes": 4, "first_scene": 0, "stride": 60, "seed": 0, "generators": ["gates", "clutter"],
                      "noise_levels": [0.0, 0.1], "max_obstacles": 8, "teacher": FAST_TEACHER},
          "validation": {"n_scenes": 1, "first_scene": 1000, "stride": 60, "seed": 1, "generators": ["clutter"],
                         "max_obstacles": 8, "teacher": FAST_TEACHER},
          "network": {"width": 16, "layers": 1, "heads": 2, "max_obstacles": 8},
          "steps": 4, "batch_size": 4, "lr": 0.003, "seed": 0,
          "weights": {"q": 1.0, "v": 0.1, "beta": 1.0, "alpha": 1.0, "mu": 0.1, "port": 1.0, "multi": 0.5},
          "multi_starts": 1, "checkpoint_every": 2, "validate_every": 2}
DCFG = ds.DatasetConfig(**CONFIG["dataset"])


@pytest.fixture(scope="module")
def small_dataset():
    return ds.build(DCFG)


def test_teacher_beats_the_constant_policy_on_its_own_windows(small_dataset):
    score = small_dataset["manifest"]["scores_on_windows"]
    assert score["teacher"]["objective"] < 0.9 * score["constant"]["objective"]
    assert score["teacher"]["success"] > score["constant"]["success"]
    assert score["teacher"]["penetrating_windows"] == 0
    # per window too: the kept iterate is never worse than E.2 (the first iterate)
    s = small_dataset["samples"]
    assert sum(x["teacher_success"] for x in s) >= sum(x["constant_success"] for x in s)


def test_unconstrained_map_inverts_in_every_box():
    from grlsnam.coefficients import BOX

    for name, (lo, hi) in BOX.items():
        v = torch.tensor([lo + 0.1 * (hi - lo), 0.5 * (lo + hi), hi - 0.1 * (hi - lo)], dtype=torch.float64)
        back = from_unconstrained(name, torch.as_tensor(to_unconstrained(name, v.numpy())))
        assert torch.allclose(back, v, atol=1e-9), name


def test_dataset_is_deterministic_from_train_scenes_and_round_trips(small_dataset, tmp_path):
    a = small_dataset
    b = ds.build(DCFG)
    assert a["manifest"]["samples"] == len(a["samples"]) > 5
    assert all(name.startswith("train-") for name in a["manifest"]["scenes"])
    for sa, sb in zip(a["samples"], b["samples"]):
        assert np.array_equal(sa["q_ref"]["center"], sb["q_ref"]["center"])
        assert sa["coeff_ref"]["beta"] == sb["coeff_ref"]["beta"]
    s = a["samples"][0]
    T = FAST_TEACHER["horizon"]
    assert s["q_ref"]["center"].shape == (T, 2) and s["v_ref"].shape == (T, 2)
    assert len(s["coeff_ref"]["alpha_tokens"]) == len(s["tokens"]["obstacles"])
    # every generator at every noise level (a level tied to one generator would confound the two)
    assert {(x["scene"].split("-")[1], x["noise"]) for x in a["samples"]} == \
        {("gates", 0.0), ("clutter", 0.0), ("gates", 0.1), ("clutter", 0.1)}
    ds.save(a, tmp_path / "d")
    back = ds.load(tmp_path / "d")
    assert back["manifest"] == json.loads(json.dumps(a["manifest"]))
    assert np.array_equal(back["samples"][3]["q0"]["psi"], a["samples"][3]["q0"]["psi"])
    assert np.array_equal(back["rasters"][0][0], a["rasters"][0][0])


def test_a_saved_dataset_is_reused_only_by_the_code_that_built_it(small_dataset, tmp_path, monkeypatch):
    """load_or_build reuses a saved dataset of the same config and code, and rebuilds it when the
    code that makes datasets changed (a stale dataset of an older navigator passed for new)."""
    ds.save(small_dataset, tmp_path / "d")
    assert small_dataset["manifest"]["code"] == ds.code_digest()
    built = []
    monkeypatch.setattr(ds, "build", lambda config, progress=False: built.append(config) or small_dataset)
    ds.load_or_build(tmp_path / "d", DCFG)
    assert built == []                                   # same config, same code: reused
    monkeypatch.setattr(ds, "code_digest", lambda: "another-code")
    ds.load_or_build(tmp_path / "d", DCFG)
    assert built == [DCFG]                               # the code changed: rebuilt


def test_dataset_and_navigator_build_identical_tokens():
    """The tokens the navigator really hands its meta-policy (at stage starts and when obstacles
    enter the physics) equal the dataset's builder applied to the same state."""
    from grlsnam.navigation.meta_policy import ConstantMetaPolicy

    scene = family_scenes("train", 1, generators=("clutter",))[0]
    asked = []

    class Recording(ConstantMetaPolicy):
        def propose(self, tokens):
            st = nav.sim.state.numpy()
            ids = nav.slots.slot_list(0)
            window = {"q0": {k: st[k][0].astype(np.float64) for k in st}, "noise": 0.05,
                      "exit": (nav.stage_exit[0] if np.all(np.isfinite(nav.stage_exit[0])) else scene.goal).copy(),
                      "sensed_circles": nav.beliefs[0].known[ids] if ids else np.zeros((0, 3))}
            window["had_stage"] = bool(np.all(np.isfinite(nav.stage_exit[0])))
            asked.append((tokens, window))
            return super().propose(tokens)

    nav = Navigator([scene], NavigatorConfig(noise=SensingNoise.from_level(0.05), velocity_noise=0.05, t_max=300),
                    Recording(), seeds=[0])
    nav.run()
    assert len(asked) >= 4 and any(len(w["sensed_circles"]) for _, w in asked)
    assert len({tuple(np.round(t.goal, 6)) for t, _ in asked}) >= 2, "several stage exits were asked about"
    # every proposal (alpha ones included) comes after the stage update: its goal token is the
    # current stage exit, as in the training windows, never the scene-goal fallback
    assert all(w["had_stage"] for _, w in asked)
    for live, w in asked:
        built = ds.window_tokens(w, scene)
        np.testing.assert_allclose(built.obstacles, live.obstacles, rtol=0, atol=1e-6)
        np.testing.assert_allclose(built.robot, live.robot, rtol=0, atol=1e-6)
        np.testing.assert_allclose(built.goal, live.goal, rtol=0, atol=1e-6)
        assert np.array_equal(built.circle_order, live.circle_order)
        assert built.robot[4] == 0.05 and np.any(built.obstacles[:, 4] == 1.0), "noise level and wall tokens"
    # the recorder the dataset uses sees the same: its windows' tokens use the stage exit it planned
    rec_scene = family_scenes("train", 2, generators=("clutter",))
    nav2 = Navigator(rec_scene, NavigatorConfig(t_max=120), seeds=[0, 1])
    rec = ds._WindowRecorder(nav2, 30, 0.6, 0.0, [0, 1])
    nav2.run(on_step=rec)
    assert rec.windows and all(np.all(np.isfinite(w["exit"])) for w in rec.windows)


def test_training_lowers_the_held_out_loss(tmp_path):
    cfg = dict(copy.deepcopy(CONFIG), steps=60, batch_size=8, lr=0.003, validate_every=60, checkpoint_every=60)
    train(cfg, tmp_path / "t", progress=False)
    with open(tmp_path / "t" / "train_log.csv", newline="") as fh:
        val = [float(r["val_loss"]) for r in csv.DictReader(fh) if r["val_loss"]]
    assert len(val) == 2 and val[-1] < 0.7 * val[0], val
    assert (tmp_path / "t" / "loss_curve.png").stat().st_size > 1000


def test_the_task_term_is_the_teachers_objective_of_the_students_rollout(small_dataset):
    """weights.task: J (the teacher's objective) of the rollout the network's coefficients drive, and
    its gradient reaches every head of the network through the Warp tape; under task_kicks the
    noisy windows' J changes and the noise-free ones' does not."""
    from grlsnam.learning.meta_policy_net import MetaPolicyConfig, SetEncoderMetaPolicy
    from training.teacher import TeacherConfig, WindowBatch, objective
    from training.train import DTYPE, batch_loss, student_zeta, task_objective

    model = ph.RingModel(ph.RingParams(), wp.float64)
    samples = [s for s in small_dataset["samples"] if s["T"] == FAST_TEACHER["horizon"]]
    noisy = [s for s in samples if s["noise"] > 0][:3]
    calm = [s for s in samples if s["noise"] == 0][:3]
    assert noisy and calm
    part = calm + noisy
    rasters = small_dataset["rasters"]
    tcfg = TeacherConfig(**FAST_TEACHER)
    torch.manual_seed(0)
    net = SetEncoderMetaPolicy(MetaPolicyConfig(width=16, layers=1, heads=2, max_obstacles=8)).to(DTYPE)
    loss, parts = batch_loss(net, part, rasters, {"task": 1.0}, model, 0, np.random.default_rng(0), tcfg)
    batch = WindowBatch(model, part, rasters, FAST_TEACHER["horizon"])
    with torch.no_grad():
        zeta = student_zeta(net, part, batch)[0]
        J = objective(model, batch, zeta, batch.rollout(zeta), tcfg)["J"]
    assert abs(parts["task"] - float(J.mean())) < 1e-12 and abs(loss.item() - parts["task"]) < 1e-12
    loss.backward()
    for head in (net.head_robot, net.head_alpha, net.head_port):
        assert torch.count_nonzero(head.weight.grad) > 0
    with torch.no_grad():
        kicked = task_objective(model, part, rasters, zeta, tcfg, 2, seed=5)
    n = len(calm)
    assert torch.allclose(kicked[:n], J[:n], rtol=0, atol=1e-12) and torch.all(kicked[n:] != J[n:])


def test_the_best_constant_config_is_the_default_with_a_constant_network():
    """training/configs/best_constant.json trains the context-free reference by the same optimiser on
    the same windows and objective as the default config: only network.constant and the learning
    rate (five numbers, not 68 k) differ."""
    from pathlib import Path

    root = Path(__file__).resolve().parent.parent / "training" / "configs"
    default, const = load_config(root / "default.json"), load_config(root / "best_constant.json")
    assert const["network"] == {**default["network"], "constant": True}
    assert {k for k in default if default[k] != const[k]} == {"network", "lr"}
    assert default["weights"]["task"] >= 5 * max(v for k, v in default["weights"].items() if k not in ("task", "multi"))


def test_training_the_constant_on_the_task_lowers_the_held_out_objective(tmp_path, small_dataset):
    """The best-constant reference's training: Adam on the five numbers, the task term alone; J on the
    training windows (here the validation set is the training set: the optimiser is tested, not
    generalisation) falls, as val_task logs it, and the five numbers leave E.2."""
    from grlsnam.coefficients import E2_DEFAULTS
    from grlsnam.learning.meta_policy_net import load_checkpoint, tokens_to_tensors

    cfg = dict(copy.deepcopy(CONFIG), steps=16, batch_size=8, lr=0.05, validate_every=16, checkpoint_every=16,
               weights={"task": 1.0}, network=dict(CONFIG["network"], constant=True),
               validation=dict(CONFIG["dataset"], seed=0))
    for part in ("dataset", "validation"):   # the module's dataset, saved where train() reuses it
        ds.save(small_dataset, tmp_path / "c" / part)
    train(cfg, tmp_path / "c", progress=False)
    with open(tmp_path / "c" / "train_log.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    val = [float(r["val_task"]) for r in rows if r["val_task"]]
    assert len(val) == 2 and val[-1] < val[0] - 0.005, val
    net, _ = load_checkpoint(tmp_path / "c" / "meta_policy.pt")
    sample = ds.load(tmp_path / "c" / "validation")["samples"][0]
    out = net(*tokens_to_tensors([ds.sample_tokens(sample)], 8))
    assert abs(out["beta"][0].item() - E2_DEFAULTS["beta"]) > 0.05


def test_training_runs_and_resume_is_bit_for_bit(tmp_path):
    full = train(CONFIG, tmp_path / "full", progress=False)
    assert np.isfinite(full["last"]["loss"]) and full["last"]["val_loss"] != ""
    half = dict(CONFIG, steps=2)
    train(half, tmp_path / "split", progress=False)
    # the resumed run must use the same config as the checkpoint: continue with steps = 4
    state = torch.load(tmp_path / "split" / "checkpoint.pt", weights_only=True)
    state["train_config"]["steps"] = 4
    torch.save(state, tmp_path / "split" / "checkpoint.pt")
    train(CONFIG, tmp_path / "split", resume=True, progress=False)
    a = torch.load(tmp_path / "full" / "checkpoint.pt", weights_only=True)["state_dict"]
    b = torch.load(tmp_path / "split" / "checkpoint.pt", weights_only=True)["state_dict"]
    for k in a:
        assert torch.equal(a[k], b[k]), k
    log = (tmp_path / "split" / "train_log.csv").read_text().splitlines()
    assert len(log) == 1 + 4
    # a damaged train state is bad input, not a traceback
    (tmp_path / "split" / "checkpoint.pt").write_bytes(b"garbage")
    with pytest.raises(GrlsnamInputError, match="checkpoint"):
        train(CONFIG, tmp_path / "split", resume=True, progress=False)


def test_resume_is_bit_for_bit_with_the_task_term_kicks_and_a_cosine_schedule(tmp_path, monkeypatch, small_dataset):
    """The keys issue 27 added (a task weight, task_kicks, lr_schedule cosine) keep --resume bit for
    bit: a run stopped after its step-2 checkpoint and resumed ends with the uninterrupted run's
    weights (the learning rate comes from the step, the kicks from (seed, step))."""
    import training.train as tt

    cfg = dict(copy.deepcopy(CONFIG), weights={"task": 1.0, "q": 0.1, "multi": 0.5}, task_kicks=2,
               lr_schedule="cosine")
    for run in ("full", "split"):   # the module's dataset, saved where train() reuses it
        ds.save(small_dataset, tmp_path / run / "dataset")
    train(cfg, tmp_path / "full", progress=False)
    real = tt.draw_batch

    def draw(*args):
        if args[4] == 2:   # (samples, by_T, batch_size, seed, step): stop after the step-2 checkpoint
            raise KeyboardInterrupt
        return real(*args)

    monkeypatch.setattr(tt, "draw_batch", draw)
    with pytest.raises(tt.TrainInterrupted):
        train(cfg, tmp_path / "split", progress=False)
    monkeypatch.setattr(tt, "draw_batch", real)
    train(cfg, tmp_path / "split", resume=True, progress=False)
    a = torch.load(tmp_path / "full" / "checkpoint.pt", weights_only=True)
    b = torch.load(tmp_path / "split" / "checkpoint.pt", weights_only=True)
    for k in a["state_dict"]:
        assert torch.equal(a["state_dict"][k], b["state_dict"][k]), k
    assert a["optimizer"]["param_groups"][0]["lr"] == tt.learning_rate(cfg, 3) < CONFIG["lr"]


def test_a_config_with_no_positive_weight_is_refused():
    with pytest.raises(GrlsnamInputError, match="weights"):
        validate_config(dict(CONFIG, weights={"q": 0.0}))
    with pytest.raises(GrlsnamInputError, match="lr_schedule"):
        validate_config(dict(CONFIG, lr_schedule="linear"))


def test_ctrl_c_names_the_saved_step_and_the_command_that_continues(tmp_path, monkeypatch, capsys):
    """Ctrl-C in grlsnam train: exit 130 and one line with the last saved step and the command that
    continues, at any point of the run (the dataset phase included); --resume without a checkpoint
    says that it starts over."""
    import training.train as tt
    from grlsnam.cli import main

    out = tmp_path / "t"
    train(CONFIG, out, progress=False)   # builds the datasets the runs below reuse
    (out / "checkpoint.pt").unlink()
    cfg = tmp_path / "c.json"
    cfg.write_text(json.dumps(CONFIG))
    real = tt.draw_batch

    def run(stop_at, *extra):
        def draw(*args):
            if args[4] == stop_at:   # (samples, by_T, batch_size, seed, step)
                raise KeyboardInterrupt
            return real(*args)

        monkeypatch.setattr(tt, "draw_batch", draw)
        assert main(["train", "--config", str(cfg), "--out", str(out), "--quiet", *extra]) == 130
        return [line for line in capsys.readouterr().err.splitlines() if line.startswith("grlsnam:")]

    again = f"continue with: grlsnam train --config {cfg} --out {out} --quiet --resume"
    assert run(0) == [f"grlsnam: interrupted: no step of 4 is saved yet; {again}"]
    said = run(3, "--resume")
    assert said[0] == f"grlsnam: no {out / 'checkpoint.pt'} to resume from: training starts at step 0"
    assert said[1].startswith("grlsnam: interrupted: steps 1-2 of 4 are saved in ") and said[1].endswith(again)
    assert torch.load(out / "checkpoint.pt", weights_only=True)["step"] == 2
    # before the checkpoint is read (the datasets are checked first): what it holds
    monkeypatch.setattr(tt.ds, "load_or_build", lambda *a: (_ for _ in ()).throw(KeyboardInterrupt))
    said = run(None, "--resume")
    assert len(said) == 1 and said[0].startswith("grlsnam: interrupted: steps 1-2 of 4") and said[0].endswith(again)


def test_snapshots_are_a_curve_that_changes_nothing(tmp_path):
    """snapshot_every keeps step-0 and every N-th network (a learning curve) and leaves the trained
    network bit for bit as without it."""
    from grlsnam.learning.meta_policy_net import load_checkpoint

    plain = train(CONFIG, tmp_path / "plain", progress=False)
    snap = train(dict(CONFIG, snapshot_every=2), tmp_path / "snap", progress=False)
    assert plain["last"]["loss"] == snap["last"]["loss"]
    names = sorted(p.name for p in (tmp_path / "snap" / "snapshots").glob("*.pt"))
    assert names == ["step-0.pt", "step-2.pt", "step-4.pt"]
    last, _ = load_checkpoint(tmp_path / "snap" / "snapshots" / "step-4.pt")
    final, _ = load_checkpoint(tmp_path / "plain" / "meta_policy.pt")
    first, _ = load_checkpoint(tmp_path / "snap" / "snapshots" / "step-0.pt")
    for (k, a), b, c in zip(last.state_dict().items(), final.state_dict().values(), first.state_dict().values()):
        assert torch.equal(a, b), k
    assert any(not torch.equal(a, c) for a, c in zip(last.state_dict().values(), first.state_dict().values()))
    with pytest.raises(GrlsnamInputError, match="snapshot_every"):
        validate_config(dict(CONFIG, snapshot_every=0))


def test_resume_refuses_another_config(tmp_path):
    train(dict(CONFIG, steps=2), tmp_path / "r", progress=False)
    with pytest.raises(GrlsnamInputError, match="checkpoint.config"):
        train(dict(CONFIG, lr=0.01), tmp_path / "r", resume=True, progress=False)


@pytest.mark.parametrize("change, field", [
    ({"steps": 0}, "steps"), ({"steps": True}, "steps"), ({"lr": float("inf")}, "lr"), ({"lr": "1e-3"}, "lr"),
    ({"extra": 1}, "extra"), ({"network": {"width": 16, "heads": 3}}, "network.heads"),
    ({"network": {"width": 0}}, "network.width"), ({"weights": {"q": -1}}, "weights.q"),
    ({"weights": {"speed": 1}}, "weights.speed"), ({"dataset": {"family": "test-id"}}, "dataset.family"),
    ({"dataset": {"teacher": {"lr": -1}}}, "teacher"), ({"validation": {"stride": 0}}, "dataset.stride"),
])
def test_bad_configs_are_refused_before_any_work(change, field):
    cfg = copy.deepcopy(CONFIG)
    cfg.update(change)
    with pytest.raises(GrlsnamInputError, match=field.replace(".", r"\.")):
        validate_config(cfg)
    with pytest.raises(GrlsnamInputError, match="missing"):
        validate_config({k: v for k, v in CONFIG.items() if k != "seed"})
    with pytest.raises(GrlsnamInputError, match="config"):
        validate_config([CONFIG])


def test_bad_config_file_and_cli(tmp_path):
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps(dict(CONFIG, steps=0)))
    with pytest.raises(GrlsnamInputError, match="steps"):
        load_config(bad)
    (tmp_path / "latin1.json").write_bytes(b"{\"format\": \"\xe9\"}")
    with pytest.raises(GrlsnamInputError, match="UTF-8"):
        load_config(tmp_path / "latin1.json")
    with pytest.raises(GrlsnamInputError, match="directory"):
        load_config(tmp_path)
    r = subprocess.run([sys.executable, "-m", "grlsnam", "train", "--config", str(bad), "--out", str(tmp_path / "o")],
                       capture_output=True, text=True)
    assert r.returncode == 2 and "steps" in r.stderr and not (tmp_path / "o").exists()


def test_stage_table_scores_teacher_constant_and_a_policy():
    from grlsnam.navigation.meta_policy import ConstantMetaPolicy
    from eval.studies.tables import stage_table

    model = ph.RingModel(ph.RingParams(), wp.float64)
    cfg = ds.DatasetConfig(n_scenes=1, generators=("gates",), noise_levels=(0.0,), teacher={"horizon": 60})
    wins, _, rasters = ds.collect_windows(cfg, stage=True, scenes=family_scenes("train", 1, generators=("gates",),
                                                                                 start=3000))
    assert len(wins) >= 2 and all(np.array_equal(w["target"], w["exit"]) for w in wins)
    rows = stage_table({"constant": ConstantMetaPolicy(), "eager": ConstantMetaPolicy(beta=3.9, port=1.4)},
                       wins, rasters, model)
    assert rows["teacher"]["state_error"] == 0.0
    assert rows["constant"]["state_error"] > 0 and rows["constant"]["windows"] == len(wins)
    # another proposal moves the rollout: the rows differ
    assert rows["eager"]["goal_distance"] != rows["constant"]["goal_distance"]
    # each mean carries its bootstrap interval over the windows, and the count matches the rate
    for r in rows.values():
        lo, hi = r["goal_distance_interval"]
        assert lo <= r["goal_distance"] <= hi
        assert r["successes"] == pytest.approx(r["success_pct"] * r["windows"] / 100)
    lo, hi = rows["constant"]["state_error_interval"]
    assert 0 < lo <= rows["constant"]["state_error"] <= hi


def test_grlsnam_learning_curve_from_snapshots(tmp_path, monkeypatch):
    """eval.studies.grlsnam_curve: one row per snapshot (step 0 first), each from a navigator run with that
    snapshot, the I.2 numbers computed from those rows, the data budget counted from the dataset."""
    from eval.studies import grlsnam_curve as grlsnam_curve
    from grlsnam.navigation.metrics import normalised_auc

    monkeypatch.setitem(grlsnam_curve.EVAL_SCENES, "n", 2)
    cfg_path = tmp_path / "c.json"
    cfg_path.write_text(json.dumps(CONFIG))
    res = grlsnam_curve.run(cfg_path, 2, tmp_path / "curve", progress=False)
    steps = [r["gradient_step"] for r in res["curve"]]
    assert steps == [0, 2, 4]
    assert res["normalised_auc"] == pytest.approx(normalised_auc(steps, [r["success_rate"] for r in res["curve"]]))
    assert res["data"]["windows"] > 0 and res["data"]["teacher_rollout_steps"] == \
        res["data"]["windows"] * FAST_TEACHER["iterations"] * FAST_TEACHER["horizon"]
    assert (tmp_path / "curve" / "curve.png").is_file() and (tmp_path / "curve" / "curve.csv").is_file()
    for r in res["curve"] + [res["constant_policy"]]:   # each point carries its intervals
        lo, hi = r["success_interval"]
        assert lo <= r["success_rate"] <= hi and hi - lo > 0.2      # 2 episodes: a wide Wilson interval
        lo, hi = r["mean_spl_interval"]
        assert lo <= r["mean_spl"] <= hi
    # --evaluate-only: the same snapshots evaluated again without training (its record's times kept),
    # the same rows bit for bit (the navigator is deterministic); a folder without a run is refused
    again = grlsnam_curve.run(cfg_path, 3, tmp_path / "curve", progress=False, evaluate_only=True)
    assert again["curve"] == res["curve"] and again["train_wall_s"] == res["train_wall_s"]
    assert again["command"].endswith("--evaluate-only") and again["trained_by"] == res["command"]
    assert again["data"] == res["data"]        # the earlier run's config, whatever --every says now
    with pytest.raises(GrlsnamInputError, match="--evaluate-only"):
        grlsnam_curve.run(cfg_path, 2, tmp_path / "nothing", progress=False, evaluate_only=True)


def test_the_teacher_under_kicks_rolls_each_noisy_window_out_several_times(small_dataset):
    """kick_samples: each noisy window gets that many rollouts, each under its own seeded draw of
    the level's velocity kicks, and its objective is their mean; a noise-free window keeps its one
    rollout without kicks (its objective exactly as without kick samples). Kicks that never reach
    the physics, reach a noise-free window, or repeat across a window's rollouts would fail here."""
    from training.teacher import TeacherConfig, WindowBatch, constant_zeta, kick_impulses, objective, solve_batch

    samples = small_dataset["samples"]
    wins = [x for x in samples if x["noise"] == 0][:3] + [x for x in samples if x["noise"] > 0][:3]
    assert len(wins) == 6
    rasters = small_dataset["rasters"]
    model = ph.RingModel(family_scenes("train", 1)[0].robot, wp.float64)
    T = 12
    plain = WindowBatch(model, wins, rasters, T)
    kicked = WindowBatch(model, wins, rasters, T, kicks=3, seed=5)
    assert list(kicked.owner) == [0, 1, 2, 3, 3, 3, 4, 4, 4, 5, 5, 5]
    imp = kick_impulses(wins, kicked.owner, T, model.params.mass_center, 3, 5)
    assert np.array_equal(imp, kick_impulses(wins, kicked.owner, T, model.params.mass_center, 3, 5))
    assert np.all(imp[:, :3] == 0) and np.all(imp[:, 3:] != 0)
    assert not np.array_equal(imp[:, 3], imp[:, 4]), "each rollout its own draw"
    sigma = wins[3]["noise"]
    assert np.std(imp[:, 3:]) == pytest.approx(model.params.mass_center * sigma, rel=0.35)
    cfg = TeacherConfig(horizon=T)
    z = constant_zeta(plain)
    j_plain = objective(model, plain, z, plain.rollout(z), cfg)["J"]
    j_kicked = objective(model, kicked, z, kicked.rollout(z), cfg)["J"]
    assert torch.equal(j_kicked[:3], j_plain[:3])
    assert torch.all(j_kicked[3:] != j_plain[3:])
    sol = solve_batch(model, kicked, TeacherConfig(horizon=T, iterations=4))
    assert torch.all(sol["J"] <= sol["J_constant"]) and sol["zeta"]["beta"].shape == (6,)


def test_experiment_configs_are_the_imitation_config_but_for_their_one_change():
    """The configs docs/training.md's experiments cite validate and differ from the imitation config
    they were run against (the default before issue 27, experiments/imitation.json) in just what the
    docs say (a stray edit would make their numbers another experiment's); a negative kick count is
    a one-line error naming the field."""
    from pathlib import Path

    root = Path(__file__).resolve().parent.parent / "training" / "configs"
    default = load_config(root / "experiments" / "imitation.json")
    assert "task" not in default["weights"] and load_config(root / "default.json")["weights"]["task"] > 0
    kicks = load_config(root / "experiments" / "teacher-kicks.json")
    big = load_config(root / "experiments" / "scenes-72.json")
    assert kicks["dataset"]["teacher"] == {"kick_samples": 4}
    assert {**kicks, "dataset": {**kicks["dataset"], "teacher": default["dataset"].get("teacher", {})}} == \
        {**default, "dataset": {**default["dataset"], "teacher": default["dataset"].get("teacher", {})}}
    assert (big["dataset"]["n_scenes"], big["steps"]) == (72, 1200)
    assert {**big, "steps": default["steps"], "dataset": {**big["dataset"], "n_scenes": default["dataset"]["n_scenes"]}} \
        == default
    with pytest.raises(GrlsnamInputError, match="kick_samples"):
        validate_config(dict(CONFIG, dataset=dict(CONFIG["dataset"], teacher={"kick_samples": -1})))


def test_the_issue_27_experiment_configs_are_the_default_but_for_their_one_change():
    """world-frame.json differs from the default config only in the network's frame; detour.json and
    best-constant-detour.json from the default and the best-constant configs only in the teacher's
    w_detour, set alike for the dataset and the validation set (one objective J)."""
    from pathlib import Path

    root = Path(__file__).resolve().parent.parent / "training" / "configs"
    default, best = load_config(root / "default.json"), load_config(root / "best_constant.json")
    world = load_config(root / "experiments" / "world-frame.json")
    assert world["network"].pop("frame") == "world" and world == default
    for base, name in ((default, "detour.json"), (best, "best-constant-detour.json")):
        cfg = load_config(root / "experiments" / name)
        w = cfg["dataset"].pop("teacher")["w_detour"]
        assert w > 0 and cfg["validation"].pop("teacher") == {"w_detour": w} and cfg == base


def test_the_path_detour_is_zero_on_a_straight_run_and_the_length_spent_elsewhere():
    """A straight run at the target costs nothing (a stop short of it too); a run out and back along
    the way costs the extra length; a dog-leg costs its excess over the progress made; all over the
    scale."""
    from training.teacher import path_detour

    t = torch.linspace(0, 1, 11, dtype=torch.float64)[:, None]
    target = torch.tensor([[1.0, 0.0]], dtype=torch.float64)
    straight = torch.cat([0.8 * t, 0 * t], -1)[:, None]                       # (T+1, 1, 2)
    assert float(path_detour(straight, target, torch.ones(1, dtype=torch.float64))) < 1e-5
    back = torch.cat([torch.cat([0.5 * t, 0.5 - 0.2 * t[1:]]), 0 * torch.cat([t, t[1:]])], -1)[:, None]
    assert abs(float(path_detour(back, target, torch.ones(1, dtype=torch.float64))) - 0.4) < 1e-4
    leg = torch.tensor([[0.0, 0.0], [0.0, 0.3], [0.4, 0.3]], dtype=torch.float64)[:, None]
    progress = 1.0 - float(torch.linalg.vector_norm(torch.tensor([0.6, 0.3])))
    want = (0.7 - progress) / 2.0
    assert abs(float(path_detour(leg, target, 2.0 * torch.ones(1, dtype=torch.float64))) - want) < 1e-5


def test_a_dataset_solved_under_kicks_changes_only_its_noisy_windows(small_dataset):
    """The whole kicked path (solve's per-window results with several rollouts a window, the
    nominal references, the manifest and the summary): a noise-free window's teacher coefficients
    and references are exactly those of the teacher without kicks (one rollout, no kick), a noisy
    window's are not, and the manifest reports the objective solved under kicks for both policies."""
    kicked = ds.build(ds.DatasetConfig(**{**CONFIG["dataset"], "teacher": {**FAST_TEACHER, "kick_samples": 2}}))
    plain = small_dataset["samples"]
    assert len(kicked["samples"]) == len(plain)
    noisy_changed = 0
    for a, b in zip(plain, kicked["samples"]):
        assert (a["scene"], a["step"], a["noise"]) == (b["scene"], b["step"], b["noise"])
        same = all(np.array_equal(a["coeff_ref"][k], b["coeff_ref"][k]) for k in ("beta", "mu", "port", "alpha"))
        if a["noise"] == 0:
            assert same and np.array_equal(a["q_ref"]["center"], b["q_ref"]["center"])
        else:
            noisy_changed += not same
        assert b["q_ref"]["center"].shape == a["q_ref"]["center"].shape
    assert noisy_changed > 0
    score = kicked["manifest"]["scores_on_windows"]
    assert score["teacher"]["objective_under_kicks"] <= score["constant"]["objective_under_kicks"]
    assert "objective_under_kicks" not in small_dataset["manifest"]["scores_on_windows"]["teacher"]
    summ = ds.summary(kicked)
    by_noise = summ["teacher_mean_by_noise"]
    assert set(by_noise) == {"0.0", "0.1"} and sum(v["windows"] for v in by_noise.values()) == len(plain)
    # each mean carries its bootstrap interval over the windows, each share its Wilson interval
    for cell in [summ["teacher_mean"][k] for k in ("beta", "lam", "mu", "port", "alpha")] + \
            [v[k] for v in by_noise.values() for k in ("beta", "mu", "port")]:
        lo, hi = cell["interval"]
        assert lo <= cell["mean"] <= hi
    mu_mean = np.mean([x["coeff_ref"]["mu"] for x in kicked["samples"]])
    assert summ["teacher_mean"]["mu"]["mean"] == pytest.approx(mu_mean)
    from grlsnam.coefficients import near_bound
    from grlsnam.intervals import wilson

    for k, cell in summ["teacher_within_1pct_of_a_bound"].items():
        flags = near_bound(k, [x["coeff_ref"][k] for x in kicked["samples"]])
        assert cell["share"] == pytest.approx(np.mean(flags))
        lo, hi = cell["interval"]
        assert lo <= cell["share"] <= hi and (lo, hi) == pytest.approx(wilson(int(np.sum(flags)), len(flags)))


# ---------------------------------------------------------------- issue 32: progress, TensorBoard, format
@pytest.fixture(scope="module")
def progress_run(tmp_path_factory):
    """One tiny run with the progress bars on and the tensorboard package hidden: (stderr, folder)."""
    import contextlib
    import io

    out = tmp_path_factory.mktemp("progress") / "t"
    err = io.StringIO()
    key = "torch.utils.tensorboard"
    saved = sys.modules.get(key, err)
    sys.modules[key] = None   # the import fails as without the package (only this key is restored after)
    try:
        with contextlib.redirect_stderr(err):
            train(CONFIG, out, progress=True)
    finally:
        if saved is err:
            sys.modules.pop(key, None)
        else:
            sys.modules[key] = saved
    return err.getvalue(), out


def test_progress_names_each_phase_and_shows_the_held_out_loss(progress_run):
    """Each phase's line comes before its bars, the training bar's total is the step count from its
    first render, and its postfix shows every held-out loss the log records."""
    import re

    err, out = progress_run
    lines = [line for line in re.split(r"[\r\n]", err) if line.strip()]

    def first(prefix):
        return next(i for i, line in enumerate(lines) if line.startswith(prefix))

    phases = [first("grlsnam train: [1/3] training dataset"), first("grlsnam train: [2/3] validation dataset"),
              first("grlsnam train: [3/3] training")]
    teacher = [i for i, line in enumerate(lines) if line.startswith("teacher:")]
    assert phases[0] < teacher[0] < phases[1] < teacher[-1] < phases[2]
    bars = [line for line in lines if line.startswith("[3/3] training:")]
    assert bars and {re.search(r"\| *\d+/(\d+) ", line).group(1) for line in bars} == {str(CONFIG["steps"])}
    with open(out / "train_log.csv", newline="") as fh:
        logged = {(int(r["step"]), f"{float(r['val_loss']):.4f}", f"{float(r['val_task']):.4f}")
                  for r in csv.DictReader(fh) if r["val_loss"]}
    shown = {(int(step), loss, task) for loss, task, step in
             re.findall(r"val_loss=([0-9.]+), val_J=([0-9.]+) \(step (\d+)\)", err)}
    assert len(logged) >= 2 and shown == logged
    last_step, last_val, last_task = max(logged)
    assert f"val_loss={last_val}, val_J={last_task} (step {last_step})" in bars[-1]


def test_train_without_tensorboard_says_so_once(progress_run):
    err, out = progress_run
    said = [line for line in err.splitlines() if "tensorboard" in line.lower()]
    assert len(said) == 1 and "pip install 'grlsnam[tensorboard]'" in said[0], said
    assert not (out / "tensorboard").exists()


def test_train_writes_tensorboard_events_with_the_package(progress_run, tmp_path):
    pytest.importorskip("tensorboard")
    import contextlib
    import io
    import shutil

    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    _, done = progress_run
    out = tmp_path / "t"
    out.mkdir()
    for name in ("dataset", "validation"):   # the datasets of the run above, reused
        shutil.copytree(done / name, out / name)
    err = io.StringIO()
    with contextlib.redirect_stderr(err):
        train(CONFIG, out, progress=False)
    assert "tensorboard" not in err.getvalue().lower()
    acc = EventAccumulator(str(out / "tensorboard"))
    acc.Reload()
    with open(out / "train_log.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert [e.step for e in acc.Scalars("train/loss")] == [int(r["step"]) for r in rows]
    assert [e.step for e in acc.Scalars("train/val_loss")] == [int(r["step"]) for r in rows if r["val_loss"]]


@pytest.mark.parametrize("fmt", ["grlsnam-train/1", "grlsnam-train/3", None, "missing"])
def test_a_config_of_another_format_is_refused_first(fmt, tmp_path, capsys):
    """Another version's config (with a key this version lacks) is refused by its format, one line,
    before any work; so is one without a format."""
    from grlsnam.cli import main

    cfg = {k: v for k, v in CONFIG.items() if k != "format"} | {"augment": True}
    if fmt != "missing":
        cfg["format"] = fmt
    path = tmp_path / "c.json"
    path.write_text(json.dumps(cfg))
    with pytest.raises(GrlsnamInputError) as err:
        load_config(path)
    assert err.value.field == "format" and "grlsnam-train/2" in err.value.reason
    assert main(["train", "--config", str(path), "--out", str(tmp_path / "o"), "--quiet"]) == 2
    said = capsys.readouterr().err.strip().splitlines()
    assert len(said) == 1 and said[0].startswith("grlsnam: error: format:") and not (tmp_path / "o").exists()


def test_every_shipped_config_names_its_format():
    from pathlib import Path

    from training.rl.train_rl import FORMAT as RL_FORMAT, load_config as load_rl_config
    from training.train import FORMAT

    root = Path(__file__).resolve().parent.parent / "training" / "configs"
    rl = sorted((root / "rl").glob("*.json"))
    train_configs = sorted(set(root.rglob("*.json")) - set(rl))
    assert len(rl) == 3 and len(train_configs) >= 3
    assert all(load_config(p)["format"] == FORMAT for p in train_configs)
    assert all(load_rl_config(p)["format"] == RL_FORMAT for p in rl)


def test_held_out_scores_reproduce_the_manifest_and_the_teacher_never_loses(small_dataset):
    """training.held_out rolls E.2 and the teacher's own coefficients out again: their mean J is the
    one the dataset's manifest recorded when it was built (a wrong alpha-to-circle mapping would
    move the teacher's), and per window the teacher's J is never above E.2's (its best iterate)."""
    from training.held_out import report, scores

    res = scores(small_dataset, ["constant", "teacher"])
    man = small_dataset["manifest"]["scores_on_windows"]
    assert abs(res["constant"]["J"].mean() - man["constant"]["objective"]) < 1e-9
    assert abs(res["teacher"]["J"].mean() - man["teacher"]["objective"]) < 1e-9
    assert np.all(res["teacher"]["J"] <= res["constant"]["J"] + 1e-12)
    rep = report(res, "teacher")
    assert rep["constant"]["vs_teacher"]["worse_windows"] > 0 and rep["constant"]["vs_teacher"]["better_windows"] == 0
    lo, hi = rep["constant"]["J_95ci"]
    assert lo <= rep["constant"]["J"] <= hi and lo < hi
    # every other mean and rate carries its interval too
    for name in ("constant", "teacher"):
        row = rep[name]
        for k in ("solved", "closest_distance", "min_clearance"):
            lo, hi = row[f"{k}_95ci"]
            assert lo <= row[k] <= hi, (name, k)
        assert row["closest_distance"] == pytest.approx(res[name]["closest_distance"].mean(), abs=1e-4)
    lo, hi = rep["constant"]["vs_teacher"]["better_share_95ci"]
    assert lo == 0.0 < hi            # 0 better windows: the Wilson interval starts at 0, and is not empty
    # against E.2, the teacher is the gap's far end, not a row of its own; a policy halfway between
    # the two on every window closes half of it, on every resample (the paired bootstrap)
    rep = report(res, "constant")
    assert rep["teacher"].get("gap_closed_vs_constant") is None
    res["half"] = {k: (None if v is None else (0.5 * (res["constant"][k] + res["teacher"][k]) if k == "J" else v))
                   for k, v in res["teacher"].items()}
    rep = report(res, "constant")
    assert rep["half"]["gap_closed_vs_constant"] == pytest.approx(0.5, abs=1e-3)
    lo, hi = rep["half"]["gap_closed_vs_constant_95ci"]
    assert lo == pytest.approx(0.5, abs=1e-3) and hi == pytest.approx(0.5, abs=1e-3)


def test_gradient_agreement_and_its_interval_are_the_statistic_of_the_resampled_windows():
    """training.gradient_stats' agreement is 1 when every window's gradient points the same way and
    0 when they cancel; its BCa interval holds the value computed on all windows, also where the
    windows barely agree (there a percentile interval of this upward-biased ratio misses it)."""
    from grlsnam.intervals import bootstrap_stat
    from training.gradient_stats import _agreement

    rng = np.random.default_rng(1)
    same = np.tile([1.0, -2.0, 0.5, 0.0, 3.0], (40, 1)) * rng.uniform(0.5, 2.0, (40, 1))
    assert _agreement(same) == pytest.approx(1.0)
    lo, hi = bootstrap_stat(same, _agreement)
    assert lo == pytest.approx(1.0) and hi == pytest.approx(1.0)
    opposed = np.concatenate([same[:20], -same[:20]])
    assert _agreement(opposed) == pytest.approx(0.0, abs=1e-12)
    for shift in (1.0, 0.3):     # clear agreement, and little: the value stays inside its interval
        mixed = rng.normal(size=(60, 25)) + np.r_[shift, np.zeros(24)]
        lo, hi = bootstrap_stat(mixed, _agreement)
        assert lo < _agreement(mixed) < hi and 0 < lo and hi < 1, shift
    lo, hi = bootstrap_stat(mixed[:, 0], np.median)
    assert lo <= np.median(mixed[:, 0]) <= hi
    assert bootstrap_stat(mixed[:1], _agreement) is None        # one window: no interval


def test_the_rollout_gradient_of_the_task_matches_finite_differences(small_dataset):
    """training.gradient_stats' per-window dJ/dz (five unconstrained coefficients, through the Warp
    tape) against central differences of J, window by window, in float64."""
    from training.gradient_stats import constant_point, window_gradients
    from training.teacher import TeacherConfig, WindowBatch, objective
    from grlsnam.coefficients import E2_DEFAULTS
    from grlsnam.learning.meta_policy_net import CONSTANT_ORDER

    model = ph.RingModel(ph.RingParams(), wp.float64)
    samples = small_dataset["samples"][:4]
    rasters = small_dataset["rasters"]
    tcfg = TeacherConfig(**FAST_TEACHER)
    z = constant_point("constant")
    g = window_gradients(model, samples, rasters, z, 12, tcfg)

    def J(zz):
        batch = WindowBatch(model, samples, rasters, 12)
        zeta = {k: from_unconstrained(k, zz[i].expand(len(samples))) for i, k in enumerate(CONSTANT_ORDER) if k != "alpha"}
        alpha = torch.full((len(samples), batch.world.n_max), E2_DEFAULTS["alpha"], dtype=torch.float64)
        for b, s in enumerate(samples):   # the sensed circles take z's alpha, as in training
            for _, k in ds.circle_token_pairs(s, 16):
                alpha[b, k] = from_unconstrained("alpha", zz[CONSTANT_ORDER.index("alpha")])
        zeta["alpha"] = alpha
        with torch.no_grad():
            return objective(model, batch, zeta, batch.rollout(zeta), tcfg)["J"].numpy()

    h = 1e-5
    for i in range(5):
        e = torch.zeros(5, dtype=torch.float64)
        e[i] = h
        fd = (J(z + e) - J(z - e)) / (2 * h)
        assert np.allclose(g[:, i], fd, rtol=1e-4, atol=1e-7), (CONSTANT_ORDER[i], g[:, i], fd)
    assert np.abs(g).max() > 1e-4 and np.abs(g[:, CONSTANT_ORDER.index("alpha")]).max() > 0
