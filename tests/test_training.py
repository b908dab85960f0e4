"""Meta-policy training (Algorithm 2): dataset determinism, the loop, bit-for-bit resume, refusals."""

import json
import subprocess
import sys

import numpy as np
import pytest
import torch

from grlsnam.errors import GrlsnamInputError
from training import dataset as ds
from training.train import load_config, train

CONFIG = {"format": "grlsnam-train/1",
          "dataset": {"n_scenes": 2, "first_scene": 0, "stride": 25, "seed": 0, "generators": ["gates", "clutter"]},
          "validation": {"n_scenes": 1, "first_scene": 1000, "stride": 50, "seed": 1, "generators": ["clutter"]},
          "network": {"width": 16, "layers": 1, "heads": 2, "max_obstacles": 8},
          "steps": 4, "batch_size": 4, "lr": 0.003, "seed": 0,
          "weights": {"q": 1.0, "v": 0.1, "mu": 0.1, "multi": 0.5},
          "multi_starts": 1, "checkpoint_every": 2, "validate_every": 2}


def test_dataset_is_deterministic_and_from_train_scenes(tmp_path):
    cfg = ds.DatasetConfig(n_scenes=2, stride=25, generators=("gates", "clutter"))
    a, b = ds.build(cfg), ds.build(cfg)
    assert a["manifest"]["samples"] == len(a["samples"]) > 5
    assert all(name.startswith("train-") for name in a["manifest"]["scenes"])
    for sa, sb in zip(a["samples"], b["samples"]):
        assert sa["T"] == sb["T"] and np.array_equal(sa["q_ref"]["center"], sb["q_ref"]["center"])
    s = a["samples"][0]
    assert 2 <= s["T"] <= 6 and s["q_ref"]["center"].shape == (s["T"], 2) and s["v_ref"].shape == (s["T"], 2)
    assert len(s["coeff_ref"]["alpha"]) == len(s["circles"])
    ds.save(a, tmp_path / "d")
    back = ds.load(tmp_path / "d")
    assert back["manifest"] == json.loads(json.dumps(a["manifest"]))
    assert np.array_equal(back["samples"][3]["q0"]["psi"], a["samples"][3]["q0"]["psi"])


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


def test_resume_refuses_another_config(tmp_path):
    train(dict(CONFIG, steps=2), tmp_path / "r", progress=False)
    with pytest.raises(GrlsnamInputError, match="checkpoint.config"):
        train(dict(CONFIG, lr=0.01), tmp_path / "r", resume=True, progress=False)


def test_bad_config_and_cli(tmp_path):
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps(dict(CONFIG, steps=0)))
    with pytest.raises(GrlsnamInputError, match="steps"):
        load_config(bad)
    r = subprocess.run([sys.executable, "-m", "grlsnam", "train", "--config", str(bad), "--out", str(tmp_path / "o")],
                       capture_output=True, text=True)
    assert r.returncode == 2 and "steps" in r.stderr and not (tmp_path / "o").exists()


def test_short_rollout_table_and_shipped_checkpoint():
    import warp as wp

    from grlsnam import physics as ph
    from grlsnam.meta_policy import ConstantMetaPolicy
    from grlsnam.meta_policy_net import LearnedMetaPolicy, load_checkpoint
    from training.tables import short_rollout_table

    samples = ds.build(ds.DatasetConfig(n_scenes=1, stride=60, generators=("gates",)))["samples"][:4]
    row = short_rollout_table(ConstantMetaPolicy(), samples, ph.RingModel(ph.RingParams(), wp.float64))
    assert row["samples"] == len(samples) and 0 <= row["success_pct"] <= 100 and row["state_error"] >= 0
    from pathlib import Path

    import grlsnam

    ckpt = Path(grlsnam.__file__).parent / "checkpoints" / "meta_policy_default.pt"
    assert ckpt.stat().st_size < 5_000_000
    from grlsnam.meta_policy import Tokens

    net, extra = load_checkpoint(ckpt)
    assert extra["step"] == 600
    prop = LearnedMetaPolicy(net).propose(Tokens(np.zeros((0, 5)), np.zeros(4), np.array([1.0, 0.0, 1.0])))
    assert prop.beta > 0 and prop.mu >= 0
