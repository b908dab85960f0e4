"""Algorithm 2: offline training of the meta-policy g_xi with gradients from Warp rollouts.

For a batch (one horizon T per batch): g_xi proposes (beta, lambda, alpha_i, mu, u_f) from the
tokens; the T-step port-Hamiltonian rollout runs in Warp through :mod:`grlsnam.bridge` (the
physics has no torch copy); the loss is eq. 48:
  w_q ||q - q_ref||^2 + w_v ||v - v_ref||^2 + w_mu (mu - mu_ref)^2 + w_d L_multi,
where L_multi re-rolls M perturbed starts next to the nearest obstacle with momentum towards it
and adds softplus((r_min - clr)/d_hat), clr = the soft minimum clearance along the re-roll
(Algorithm 2 lines 7-14). Adam. Checkpoints are atomic and carry the config and version;
``--resume`` continues bit for bit (batches are drawn from an RNG seeded by (seed, step)).
"""

from __future__ import annotations

import copy
import csv
import json
import os
import time
from pathlib import Path

import numpy as np
import torch
import warp as wp
from tqdm import tqdm

from grlsnam import __version__
from grlsnam import physics as ph
from grlsnam.bridge import RolloutEngine, warp_rollout
from grlsnam.errors import GrlsnamInputError
from grlsnam.meta_policy import Tokens
from grlsnam.meta_policy_net import MetaPolicyConfig, SetEncoderMetaPolicy, save_checkpoint, tokens_to_tensors

from . import dataset as ds

FORMAT = "grlsnam-train/1"
LOG_FIELDS = ["step", "loss", "q", "v", "mu", "multi", "val_loss"]
DTYPE = torch.float64


def load_config(path) -> dict:
    p = Path(path)
    if not p.exists():
        raise GrlsnamInputError("--config", str(p), "file not found")
    try:
        cfg = json.loads(p.read_text())
    except json.JSONDecodeError as exc:
        raise GrlsnamInputError("--config", str(p), f"invalid JSON at line {exc.lineno}") from None
    if cfg.get("format") != FORMAT:
        raise GrlsnamInputError("format", cfg.get("format"), f"expected {FORMAT!r}")
    for key in ("steps", "batch_size", "checkpoint_every", "validate_every", "multi_starts"):
        if not isinstance(cfg.get(key), int) or cfg[key] < (0 if key == "multi_starts" else 1):
            raise GrlsnamInputError(key, cfg.get(key), "must be a positive integer")
    if not (isinstance(cfg.get("lr"), (int, float)) and cfg["lr"] > 0):
        raise GrlsnamInputError("lr", cfg.get("lr"), "must be > 0")
    return cfg


def _state_tensors(samples, key):
    return torch.as_tensor(np.stack([s["q0"][key] for s in samples]), dtype=DTYPE)


def batch_loss(net, samples, weights, model, multi_starts: int, rng: np.random.Generator) -> tuple[torch.Tensor, dict]:
    """Eq. 48 on one batch of samples sharing a horizon T."""
    T = int(samples[0]["T"])
    cap = net.config.max_obstacles
    circles = [np.asarray(s["circles"]).reshape(-1, 3)[:cap] for s in samples]
    world = ph.RingWorld.build(model, circles)
    goal = np.stack([s["goal"] for s in samples])
    engine = RolloutEngine(model, world, goal, T)
    toks = [Tokens(np.asarray(s["tokens"]["obstacles"]).reshape(-1, 5), s["tokens"]["robot"], s["tokens"]["goal"])
            for s in samples]
    out = net(*tokens_to_tensors(toks, cap, DTYPE))
    n_max = world.n_max
    alpha = out["alpha"][:, :n_max] if out["alpha"].shape[1] >= n_max else torch.nn.functional.pad(
        out["alpha"], (0, n_max - out["alpha"].shape[1]))
    heading = goal - np.stack([s["q0"]["center"] for s in samples])
    heading = torch.as_tensor(heading / np.maximum(np.linalg.norm(heading, axis=1, keepdims=True), 1e-9), dtype=DTYPE)
    ctrl = {"beta": out["beta"], "lam": out["lam"], "alpha": alpha, "mu": out["mu"],
            "port": out["port"][:, None] * heading}
    init = {k: _state_tensors(samples, k) for k in ds.STATE_KEYS}
    traj = warp_rollout(engine, init, ctrl)
    q_ref = {k: torch.as_tensor(np.stack([s["q_ref"][k] for s in samples]), dtype=DTYPE).transpose(0, 1)
             for k in ("center", "theta", "scale")}
    v_ref = torch.as_tensor(np.stack([s["v_ref"] for s in samples]), dtype=DTYPE).transpose(0, 1)
    l_q = ((traj["center"][1:] - q_ref["center"]) ** 2).sum(-1).mean() + ((traj["theta"][1:] - q_ref["theta"]) ** 2).mean() \
        + ((traj["scale"][1:] - q_ref["scale"]) ** 2).mean()
    l_v = ((traj["p_center"][1:] / model.params.mass_center - v_ref) ** 2).sum(-1).mean()
    mu_ref = torch.as_tensor([s["coeff_ref"]["mu"] for s in samples], dtype=DTYPE)
    l_mu = ((out["mu"] - mu_ref) ** 2).mean()
    l_multi = torch.zeros((), dtype=DTYPE)
    params = model.params
    for _ in range(multi_starts):
        m_init = {k: v.clone() for k, v in init.items()}
        keep = []
        for b, c in enumerate(circles):
            if not len(c):
                continue
            x = init["center"][b].numpy()
            k = int(np.argmin(np.linalg.norm(c[:, :2] - x, axis=1) - c[:, 2]))
            ang = rng.uniform(0, 2 * np.pi)
            gap = params.r_min + rng.uniform(0.0, 0.2)
            pos = c[k, :2] + (c[k, 2] + params.rest_radius * params.shrink + gap) * np.array([np.cos(ang), np.sin(ang)])
            towards = (c[k, :2] - pos) / np.linalg.norm(c[k, :2] - pos)
            m_init["center"][b] = torch.as_tensor(pos, dtype=DTYPE)
            m_init["p_center"][b] = torch.as_tensor(towards * rng.uniform(0.2, 0.5) * params.mass_center, dtype=DTYPE)
            keep.append(b)
        if not keep:
            continue
        mt = warp_rollout(engine, m_init, ctrl)
        d_soft = -torch.log(mt["soft_sum"]) / params.soft_kappa       # (T, B) soft clearance per step
        clr = -torch.logsumexp(-params.soft_kappa * d_soft, dim=0) / params.soft_kappa  # soft min over time
        idx = torch.as_tensor(keep)
        l_multi = l_multi + torch.nn.functional.softplus((params.r_min - clr[idx]) / params.dhat).mean() / multi_starts
    w = weights
    loss = w["q"] * l_q + w["v"] * l_v + w["mu"] * l_mu + w["multi"] * l_multi
    parts = {"loss": loss, "q": l_q, "v": l_v, "mu": l_mu, "multi": l_multi}
    return loss, {k: float(v.detach()) for k, v in parts.items()}


def _batches_by_T(samples):
    by_T = {}
    for i, s in enumerate(samples):
        by_T.setdefault(int(s["T"]), []).append(i)
    return by_T


def draw_batch(samples, by_T, batch_size, seed, step):
    rng = np.random.default_rng([seed, step])
    T = sorted(by_T)[int(rng.integers(len(by_T)))]
    idx = rng.choice(by_T[T], size=min(batch_size, len(by_T[T])), replace=False)
    return [samples[i] for i in idx], np.random.default_rng([seed, step, 1])


def train(config: dict, out_dir, resume: bool = False, progress: bool = True) -> dict:
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    torch.manual_seed(config["seed"])
    data_dir = out / "dataset"
    samples = ds.load_or_build(data_dir, config["dataset"], progress)["samples"]
    vsamples = ds.load_or_build(out / "validation", config["validation"], progress)["samples"]
    if not samples:
        raise GrlsnamInputError("dataset", str(data_dir), "no samples (no successful navigator run)")
    net_cfg = MetaPolicyConfig(**config["network"])
    net = SetEncoderMetaPolicy(net_cfg).to(DTYPE)
    opt = torch.optim.Adam(net.parameters(), lr=config["lr"])
    model = ph.RingModel(ph.RingParams(), wp.float64)
    start = 0
    ckpt = out / "checkpoint.pt"
    if resume and ckpt.exists():
        payload = torch.load(ckpt, weights_only=True)
        if payload.get("version") != __version__:
            raise GrlsnamInputError("checkpoint.version", payload.get("version"), f"this is grlsnam {__version__}")
        if payload.get("train_config") != json.loads(json.dumps(config)):
            raise GrlsnamInputError("checkpoint.config", str(ckpt), "was written with another training config")
        net.load_state_dict(payload["state_dict"])
        opt.load_state_dict(payload["optimizer"])
        start = int(payload["step"])
    by_T = _batches_by_T(samples)
    log_path = out / "train_log.csv"
    kept = []
    if resume and start > 0 and log_path.exists():  # keep the rows before the checkpoint: the resumed log is the straight one
        with open(log_path, newline="") as old:
            kept = [r for r in csv.DictReader(old) if int(r["step"]) < start]
    fh = open(log_path, "w", newline="")
    writer = csv.DictWriter(fh, fieldnames=LOG_FIELDS)
    writer.writeheader()
    writer.writerows(kept)
    try:  # TensorBoard if installed (optional)
        from torch.utils.tensorboard import SummaryWriter

        tb = SummaryWriter(str(out / "tensorboard"))
    except Exception:  # noqa: BLE001 - not installed: the CSV log is the record
        tb = None
    t0 = time.perf_counter()
    bar = tqdm(range(start, config["steps"]), desc="train", unit="step", disable=not progress, initial=start,
               total=config["steps"])
    last = {}
    for step in bar:
        batch, rng = draw_batch(samples, by_T, config["batch_size"], config["seed"], step)
        loss, parts = batch_loss(net, batch, config["weights"], model, config["multi_starts"], rng)
        opt.zero_grad()
        loss.backward()
        torch.nn.utils.clip_grad_norm_(net.parameters(), 10.0)
        opt.step()
        row = {"step": step, **parts, "val_loss": ""}
        if vsamples and ((step + 1) % config["validate_every"] == 0 or step + 1 == config["steps"]):
            row["val_loss"] = validate(net, vsamples, config, model)
        writer.writerow(row)
        fh.flush()
        if tb is not None:
            for k, v in row.items():
                if k != "step" and v != "":
                    tb.add_scalar(f"train/{k}", float(v), step)
        bar.set_postfix(loss=f"{parts['loss']:.4f}")
        last = row
        if (step + 1) % config["checkpoint_every"] == 0 or step + 1 == config["steps"]:
            payload = {"format": "grlsnam-train-state/1", "version": __version__, "step": step + 1,
                       "train_config": json.loads(json.dumps(config)), "state_dict": net.state_dict(),
                       "optimizer": opt.state_dict()}
            tmp = ckpt.with_name(ckpt.name + ".tmp")
            torch.save(payload, tmp)
            os.replace(tmp, ckpt)
            # the shipped policy: a float32 copy (converting the live float64 net would lose bits)
            save_checkpoint(out / "meta_policy.pt", copy.deepcopy(net).float(),
                            {"step": step + 1, "seed": config["seed"], "wall_s": time.perf_counter() - t0})
    fh.close()
    if tb is not None:
        tb.close()
    return {"steps": config["steps"], "last": last, "wall_s": time.perf_counter() - t0,
            "samples": len(samples), "validation_samples": len(vsamples)}


def validate(net, vsamples, config, model) -> float:
    by_T = _batches_by_T(vsamples)
    losses = []
    with torch.no_grad():
        for T in sorted(by_T):
            batch = [vsamples[i] for i in by_T[T][: config["batch_size"]]]
            loss, _ = batch_loss(net, batch, config["weights"], model, 0, np.random.default_rng(0))
            losses.append(float(loss))
    return float(np.mean(losses))
