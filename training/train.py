"""Algorithm 2: offline training of the meta-policy g_xi with gradients from Warp rollouts.

For a batch (one horizon T per batch): g_xi proposes (beta, lambda, alpha_i, mu, u_f) from the
tokens; the T-step port-Hamiltonian rollout runs in Warp through :mod:`grlsnam.physics.bridge` (the
physics has no torch copy); the loss is
  w_task J(rollout of g_xi(tokens)) + w_q ||q - q_ref||^2 + w_v ||v - v_ref||^2
  + sum_k w_k ((zeta_k - zeta_k,ref) / width_k)^2 + w_d L_multi,
where J is the task objective itself (the teacher's, ``training.teacher.objective``: progress,
clearance, penetration, smoothness, prior) of the rollout the student's coefficients drive, its
gradient reaching xi through the Warp tape (issue 27); with ``task_kicks`` K > 0 a window at
sensing-noise level sigma is rolled out K times under that level's velocity kicks and J is their
mean. The imitation terms (eq. 48 and the coefficient supervision) stay as minor terms. L_multi
re-rolls M perturbed starts next to the nearest obstacle with momentum towards it and adds softplus((r_min - clr)/d_hat), clr = the soft minimum clearance along the re-roll
(Algorithm 2 lines 7-14). Adam. Checkpoints are atomic and carry the config and version;
``--resume`` continues bit for bit (batches are drawn from an RNG seeded by (seed, step)).

Progress (stderr): a line naming each phase (1/3 the training dataset, 2/3 the validation dataset:
navigator runs, then the teacher; 3/3 the gradient steps), and the training bar with the batch loss
and the latest held-out loss. TensorBoard (the ``[tensorboard]`` extra): ``OUT/tensorboard``; without
the package one line on stderr says so and the CSV log is the record.
"""

from __future__ import annotations

import copy
import csv
import json
import os
import platform
import shutil
import sys
import time
from pathlib import Path

import numpy as np
import torch
import warp as wp
from tqdm import tqdm

from grlsnam import __version__, jsonio
from grlsnam import physics as ph
from grlsnam.physics.bridge import warp_rollout
from grlsnam.coefficients import BOX, E2_DEFAULTS, box_width
from grlsnam.errors import GrlsnamInputError, is_int, is_number
from grlsnam.learning.meta_policy_net import MetaPolicyConfig, SetEncoderMetaPolicy, save_checkpoint, tokens_to_tensors

from . import TENSORBOARD_EXTRA, dataset as ds
from .teacher import OBJECTIVE_FIELDS, TeacherConfig, WindowBatch, objective, soft_clearance

FORMAT = "grlsnam-train/2"
TENSORBOARD_DIR = "tensorboard"   # OUT/tensorboard: the SummaryWriter's folder
WEIGHT_KEYS = ("task", "q", "v", "beta", "lam", "alpha", "mu", "port", "multi")
LOG_FIELDS = ["step", "loss", *WEIGHT_KEYS, "val_loss", "val_task"]
CONFIG_KEYS = {"format", "dataset", "validation", "network", "steps", "batch_size", "lr", "seed", "weights",
               "multi_starts", "checkpoint_every", "validate_every"}
# snapshot_every: keep snapshots/step-N.pt (step 0 included) every N steps, a learning curve;
# task_kicks: rollouts per noisy window under its level's velocity kicks in the task term (0: none);
# lr_schedule: "constant" (the default) or "cosine" (lr * (1 + cos(pi step / steps)) / 2, from the step:
# a resumed run continues on the same curve)
OPTIONAL_KEYS = {"snapshot_every", "task_kicks", "lr_schedule"}
LR_SCHEDULES = ("constant", "cosine")
DTYPE = torch.float64


def validate_config(cfg) -> dict:
    """Check the whole training config (before any dataset is built); one-line errors."""
    if not isinstance(cfg, dict):
        raise GrlsnamInputError("config", type(cfg).__name__, "must be a JSON object")
    if "format" not in cfg:   # checked first: a config of another version is refused as such
        raise GrlsnamInputError("format", None, f"missing: a training config says \"format\": {FORMAT!r}")
    if cfg["format"] != FORMAT:
        raise GrlsnamInputError("format", cfg["format"], f"this grlsnam reads training configs of format {FORMAT!r} only")
    missing = sorted(CONFIG_KEYS - set(cfg))
    if missing:
        raise GrlsnamInputError(missing[0], None, "missing")
    unknown = sorted(set(cfg) - CONFIG_KEYS - OPTIONAL_KEYS)
    if unknown:
        raise GrlsnamInputError(unknown[0], cfg[unknown[0]], "unknown key")
    for key in ("steps", "batch_size", "checkpoint_every", "validate_every", "multi_starts", "seed", "snapshot_every",
                "task_kicks"):
        if key not in cfg:   # only an optional key can be absent here
            continue
        v = cfg[key]
        low = 0 if key in ("multi_starts", "seed", "task_kicks") else 1
        if not is_int(v) or v < low:
            raise GrlsnamInputError(key, v, f"must be an integer >= {low}")
    if cfg.get("lr_schedule", "constant") not in LR_SCHEDULES:
        raise GrlsnamInputError("lr_schedule", cfg["lr_schedule"], f"choose from {list(LR_SCHEDULES)}")
    if not (is_number(cfg["lr"]) and 0 < cfg["lr"] <= 1):
        raise GrlsnamInputError("lr", cfg["lr"], "must be a finite number in (0, 1]")
    w = cfg["weights"]
    if not isinstance(w, dict):
        raise GrlsnamInputError("weights", w, "must be an object")
    for k, v in w.items():
        if k not in WEIGHT_KEYS:
            raise GrlsnamInputError(f"weights.{k}", v, f"unknown loss term; choose from {list(WEIGHT_KEYS)}")
        if not (is_number(v) and v >= 0):
            raise GrlsnamInputError(f"weights.{k}", v, "must be a finite number >= 0")
    if not any(v > 0 for v in w.values()):
        raise GrlsnamInputError("weights", w, "needs at least one loss term with a weight > 0")
    if not isinstance(cfg["network"], dict):
        raise GrlsnamInputError("network", cfg["network"], "must be an object")
    unknown = sorted(set(cfg["network"]) - set(MetaPolicyConfig.__dataclass_fields__))
    if unknown:
        raise GrlsnamInputError(f"network.{unknown[0]}", cfg["network"][unknown[0]], "unknown key")
    net = MetaPolicyConfig(**cfg["network"])
    for name in ("dataset", "validation"):
        d = ds.dataset_config(cfg[name], name)
        if d.max_obstacles != net.max_obstacles:
            raise GrlsnamInputError(f"{name}.max_obstacles", d.max_obstacles,
                                    f"must equal network.max_obstacles {net.max_obstacles}")
    train_j, val_j = (TeacherConfig(**ds.dataset_config(cfg[n], n).teacher) for n in ("dataset", "validation"))
    for f in OBJECTIVE_FIELDS:   # one objective J: the task term's and the held-out one's
        if getattr(train_j, f) != getattr(val_j, f):
            raise GrlsnamInputError(f"validation.teacher.{f}", getattr(val_j, f),
                                    f"must equal dataset.teacher.{f} {getattr(train_j, f)} (one objective J for both)")
    return cfg


def load_config(path) -> dict:
    return validate_config(jsonio.read(path, "--config"))


def _stack(samples, get):
    return torch.as_tensor(np.stack([np.asarray(get(s), dtype=np.float64) for s in samples]), dtype=DTYPE)


def student_zeta(net, samples, batch: WindowBatch) -> tuple[dict, dict]:
    """The network's proposal on the samples' tokens, as the teacher's world's coefficients:
    alpha of each true circle is the alpha of the token it was sensed as (E.2's where unsensed)."""
    cap = net.config.max_obstacles
    out = net(*tokens_to_tensors([ds.sample_tokens(s) for s in samples], cap, DTYPE))
    zeta = {"beta": out["beta"], "lam": out["lam"], "mu": out["mu"], "port": out["port"],
            "alpha": circle_alpha(samples, out["alpha"], batch.world.n_max, cap)}
    return zeta, out


def circle_alpha(samples, token_alpha: torch.Tensor, n_max: int, cap: int) -> torch.Tensor:
    """(B, n_max) alpha of each true circle of the teacher's world from the (B, cap) alpha of the
    tokens: a circle takes the alpha of the token it was sensed as, E.2's where it was not sensed."""
    alpha = torch.full((len(samples), n_max), E2_DEFAULTS["alpha"], dtype=token_alpha.dtype)
    rows, cols, src = [], [], []
    for b, s in enumerate(samples):
        for j, k in ds.circle_token_pairs(s, cap):
            rows.append(b), cols.append(k), src.append(j)
    if rows:  # (rows, cols) are unique: a circle sensed as two tokens takes the nearer one's alpha
        alpha = alpha.index_put((torch.as_tensor(rows), torch.as_tensor(cols)), token_alpha[rows, src])
    return alpha


def _coefficient_losses(out, samples, cap: int) -> dict:
    """Squared errors against the teacher's coefficients, each over its box width (alpha in log space)."""
    losses = {}
    for k in ("beta", "lam", "mu", "port"):
        ref = torch.as_tensor([float(s["coeff_ref"][k]) for s in samples], dtype=DTYPE)
        losses[k] = (((out[k] - ref) / box_width(k)) ** 2).mean()
    ref = torch.full(out["alpha"].shape, np.nan, dtype=DTYPE)
    for b, s in enumerate(samples):
        a = np.asarray(s["coeff_ref"]["alpha_tokens"], dtype=np.float64)[:cap]
        ref[b, : len(a)] = torch.as_tensor(a)
    have = torch.isfinite(ref)
    lo, hi = BOX["alpha"]
    err = (torch.log(out["alpha"].clamp_min(lo)) - torch.log(torch.nan_to_num(ref, nan=1.0))) / np.log(hi / lo)
    losses["alpha"] = (err ** 2 * have).sum() / have.sum().clamp_min(1)
    return losses


def _multi_start_loss(model, batch: WindowBatch, zeta, multi_starts: int, rng: np.random.Generator) -> torch.Tensor:
    """L_multi (Algorithm 2 lines 7-14): starts next to the nearest true circle, moving towards it."""
    params = model.params
    l_multi = torch.zeros((), dtype=DTYPE)
    circles = [np.asarray(w["true_circles"]).reshape(-1, 3) for w in batch.windows]
    for _ in range(multi_starts):
        m_init = {k: v.clone() for k, v in batch.init.items()}
        keep = []
        for b, c in enumerate(circles):
            if not len(c):
                continue
            x = batch.init["center"][b].numpy()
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
        # a re-roll driven into an obstacle can end in the barrier's deep-penetration branch, whose
        # adjoint is not finite: such a re-roll contributes its loss but no gradient
        ctrl = {k: v.clone() for k, v in batch.controls(zeta).items()}
        for v in ctrl.values():
            if v.requires_grad:
                v.register_hook(lambda g: torch.nan_to_num(g, nan=0.0, posinf=0.0, neginf=0.0))
        mt = warp_rollout(batch.engine, m_init, ctrl)
        d_soft = soft_clearance(model, mt["soft_sum"])                                   # (T, B)
        clr = -torch.logsumexp(-params.soft_kappa * d_soft, dim=0) / params.soft_kappa   # soft min over time
        idx = torch.as_tensor(keep)
        l_multi = l_multi + torch.nn.functional.softplus((params.r_min - clr[idx]) / params.dhat).mean() / multi_starts
    return l_multi


def task_objective(model, samples, rasters, zeta: dict, teacher: TeacherConfig, kicks: int, seed: int) -> torch.Tensor:
    """J per window (B,) of the rollouts the student's ``zeta`` drives on the windows' true world:
    the teacher's objective, under ``kicks`` velocity-kick draws per noisy window (0: nominal)."""
    batch = WindowBatch(model, samples, rasters, int(samples[0]["T"]), kicks, seed)
    return objective(model, batch, zeta, batch.rollout(zeta), teacher)["J"]


def batch_loss(net, samples, rasters, weights, model, multi_starts: int, rng: np.random.Generator,
               teacher: TeacherConfig = TeacherConfig(), task_kicks: int = 0) -> tuple[torch.Tensor, dict]:
    """The task objective plus eq. 48 with coefficient supervision, on one batch of teacher-solved windows:
      w_task mean J + w_q ||q - q_ref||^2 + w_v ||v - v_ref||^2 + sum_k w_k ((zeta_k - zeta_k,ref) / width_k)^2
      + w_d L_multi,
    k in beta, lambda, alpha (log space), mu, u_f; the rollouts are Warp's, on the teacher's world.
    ``rng`` (seeded by the step) draws the task term's kick seed first, then L_multi's starts: with
    ``task_kicks`` > 0 the multi-start draws are others than without (the shipped checkpoint was
    trained so; a separate stream would not reproduce it)."""
    T = int(samples[0]["T"])
    batch = WindowBatch(model, samples, rasters, T)
    zeta, out = student_zeta(net, samples, batch)
    traj = batch.rollout(zeta)
    if task_kicks > 0 and weights.get("task", 0) > 0:   # kicked rollouts: their own batch, seeded by the draw
        task = task_objective(model, samples, rasters, zeta, teacher, task_kicks, int(rng.integers(2 ** 31)))
    else:   # the nominal rollout above is the task's
        task = objective(model, batch, zeta, traj, teacher)["J"]
    q_ref = {k: _stack(samples, lambda s, k=k: s["q_ref"][k]).transpose(0, 1) for k in ("center", "theta", "scale")}
    v_ref = _stack(samples, lambda s: s["v_ref"]).transpose(0, 1)
    parts = {"task": task.mean(),
             "q": ((traj["center"][1:] - q_ref["center"]) ** 2).sum(-1).mean()
             + ((traj["theta"][1:] - q_ref["theta"]) ** 2).mean() + ((traj["scale"][1:] - q_ref["scale"]) ** 2).mean(),
             "v": ((traj["p_center"][1:] / model.params.mass_center - v_ref) ** 2).sum(-1).mean()}
    parts |= _coefficient_losses(out, samples, net.config.max_obstacles)
    parts["multi"] = _multi_start_loss(model, batch, zeta, multi_starts, rng) if weights.get("multi", 0) > 0 \
        else torch.zeros((), dtype=DTYPE)
    # terms without weight stay out of the sum (so out of the backward): a non-finite term the
    # config does not ask for must not turn the loss or its gradient into NaN
    loss = sum(float(weights[k]) * parts[k] for k in WEIGHT_KEYS if float(weights.get(k, 0.0)) > 0)
    return loss, {"loss": float(loss.detach())} | {k: float(v.detach()) for k, v in parts.items()}


def learning_rate(config: dict, step: int) -> float:
    """The step's learning rate under the config's ``lr_schedule``."""
    if config.get("lr_schedule", "constant") == "cosine":
        return float(config["lr"] * 0.5 * (1.0 + np.cos(np.pi * step / config["steps"])))
    return float(config["lr"])


def _batches_by_T(samples):
    by_T = {}
    for i, s in enumerate(samples):
        by_T.setdefault(int(s["T"]), []).append(i)
    return by_T


def draw_batch(samples, by_T, batch_size, seed, step):
    """The step's windows and the RNG of its random terms (kicks, L_multi), both from (seed, step)."""
    rng = np.random.default_rng([seed, step])
    T = sorted(by_T)[int(rng.integers(len(by_T)))]
    idx = rng.choice(by_T[T], size=min(batch_size, len(by_T[T])), replace=False)
    return [samples[i] for i in idx], np.random.default_rng([seed, step, 1])


def _load_train_state(ckpt: Path) -> dict:
    try:
        payload = torch.load(ckpt, weights_only=True)
    except Exception as exc:  # noqa: BLE001 - a damaged or foreign file is bad input
        raise GrlsnamInputError("checkpoint", str(ckpt), f"cannot load ({type(exc).__name__}); delete it to start over") from None
    if not isinstance(payload, dict) or payload.get("format") != "grlsnam-train-state/2":
        raise GrlsnamInputError("checkpoint.format", payload.get("format") if isinstance(payload, dict) else None,
                                "expected 'grlsnam-train-state/2'")
    return payload


def plot_loss_curve(log_path: Path, out_png: Path) -> Path:
    """The training and held-out loss against the step (a PNG beside the log;
    :func:`grlsnam.viz.render.loss_curve_figure` draws it)."""
    from grlsnam.viz.render import loss_curve_figure

    with open(log_path, newline="") as fh:
        rows = list(csv.DictReader(fh))
    val = [(int(r["step"]), float(r["val_loss"])) for r in rows if r["val_loss"] not in ("", None)]
    task = [(int(r["step"]), float(r["val_task"])) for r in rows if r.get("val_task") not in ("", None)]
    return loss_curve_figure([int(r["step"]) for r in rows], [float(r["loss"]) for r in rows], val, out_png, task)


class TrainInterrupted(KeyboardInterrupt):
    """Ctrl-C during :func:`train`: the first ``saved`` of ``total`` steps are in ``checkpoint`` (0: none)."""

    def __init__(self, saved: int, total: int, checkpoint: Path):
        super().__init__(saved, total, checkpoint)
        self.saved, self.total, self.checkpoint = saved, total, checkpoint


def saved_step(ckpt: Path) -> int:
    """The step a train state holds (0: none, or unreadable)."""
    if not ckpt.exists():
        return 0
    try:
        return int(_load_train_state(ckpt)["step"])
    except (GrlsnamInputError, KeyError, TypeError, ValueError):   # damaged: nothing to continue from
        return 0


def train(config: dict, out_dir, resume: bool = False, progress: bool = True) -> dict:
    """Algorithm 2 on the teacher's dataset (built first, or reused if it matches the config);
    with ``resume``, from ``out_dir/checkpoint.pt`` if there is one. Ctrl-C raises
    :class:`TrainInterrupted`, naming the last saved step."""
    validate_config(config)
    out = Path(out_dir)
    saved = {"step": None if resume else 0}   # None: the checkpoint to resume is not read yet
    try:
        return _train(config, out, resume, progress, saved)
    except KeyboardInterrupt:
        ckpt = out / "checkpoint.pt"
        step = saved_step(ckpt) if saved["step"] is None else saved["step"]
        raise TrainInterrupted(step, config["steps"], ckpt) from None


def _say(progress: bool, message: str):
    """A phase line on stderr (with the progress bars; tqdm.write keeps a live bar intact)."""
    if progress:
        tqdm.write(f"grlsnam train: {message}", file=sys.stderr)


def _dataset_phase(folder: Path, cfg, label: str, progress: bool) -> dict:
    """One dataset (built, or reused when built from this config by this code), between two phase lines."""
    scenes = f"{cfg.n_scenes} {cfg.family} scene{'s' if cfg.n_scenes != 1 else ''} from {cfg.first_scene}"
    _say(progress, f"{label}, {scenes}, in {folder}: reused if this config and code built it; else navigator runs "
                   f"('dataset: constant-policy runs': one bar per noise level, counting its episodes) and the teacher "
                   f"('teacher')")
    manifest = folder / "manifest.json"
    before = manifest.stat().st_mtime_ns if manifest.exists() else None
    t0 = time.perf_counter()
    data = ds.load_or_build(folder, cfg, progress)
    how = "reused" if before is not None and manifest.stat().st_mtime_ns == before else \
        f"built in {time.perf_counter() - t0:.0f} s"
    _say(progress, f"{label}: {len(data['samples'])} windows ({how})")
    return data


def _tensorboard(folder: Path):
    """TensorBoard's SummaryWriter in ``folder``; None, said once on stderr, without the package."""
    try:
        from torch.utils.tensorboard import SummaryWriter
    except ImportError:
        print(f"grlsnam train: no TensorBoard log: the tensorboard package is not installed ({TENSORBOARD_EXTRA}); "
              f"train_log.csv has every step", file=sys.stderr)
        return None
    return SummaryWriter(str(folder))


def _train(config: dict, out: Path, resume: bool, progress: bool, saved: dict) -> dict:
    out.mkdir(parents=True, exist_ok=True)
    torch.manual_seed(config["seed"])
    t_data = time.perf_counter()
    data = _dataset_phase(out / "dataset", ds.dataset_config(config["dataset"]), "[1/3] training dataset", progress)
    vdata = _dataset_phase(out / "validation", ds.dataset_config(config["validation"], "validation"),
                           "[2/3] validation dataset", progress)
    data_s = time.perf_counter() - t_data
    samples, vsamples = data["samples"], vdata["samples"]
    if not samples:
        raise GrlsnamInputError("dataset", str(out / "dataset"), "no windows (no navigator state to start from)")
    teacher = TeacherConfig(**ds.dataset_config(config["dataset"]).teacher)   # J: the training windows' objective
    net_cfg = MetaPolicyConfig(**config["network"])
    net = SetEncoderMetaPolicy(net_cfg).to(DTYPE)
    opt = torch.optim.Adam(net.parameters(), lr=config["lr"])
    model = ph.RingModel(ph.RingParams(), wp.float64)
    start = 0
    ckpt = out / "checkpoint.pt"
    if resume and not ckpt.exists():
        print(f"grlsnam: no {ckpt} to resume from: training starts at step 0", file=sys.stderr)
    if resume and ckpt.exists():
        payload = _load_train_state(ckpt)
        if payload.get("version") != __version__:
            raise GrlsnamInputError("checkpoint.version", payload.get("version"), f"this is grlsnam {__version__}")
        if payload.get("train_config") != json.loads(json.dumps(config)):
            raise GrlsnamInputError("checkpoint.config", str(ckpt), "was written with another training config")
        net.load_state_dict(payload["state_dict"])
        opt.load_state_dict(payload["optimizer"])
        if isinstance(payload.get("torch_rng"), torch.Tensor):  # dropout draws continue where they stopped
            torch.set_rng_state(payload["torch_rng"])
        start = int(payload["step"])
        # a kill between the two writes can leave meta_policy.pt one checkpoint ahead: derive it
        # from the train state again, so the two always describe the same step
        save_checkpoint(out / "meta_policy.pt", copy.deepcopy(net).float(),
                        {"step": start, "seed": config["seed"], "resumed": True})
    saved["step"] = start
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
    tb = _tensorboard(out / TENSORBOARD_DIR)   # optional: the [tensorboard] extra
    t0 = time.perf_counter()
    todo = f"steps {start + 1}-{config['steps']}" if start < config["steps"] else "no step left"
    _say(progress, f"[3/3] training: {todo} of {config['steps']} (batch loss; held-out loss on {len(vsamples)} "
                   f"validation windows every {config['validate_every']} steps)")
    bar = tqdm(range(start, config["steps"]), desc="[3/3] training", unit="step", disable=not progress,
               initial=start, total=config["steps"])
    val_shown = ""   # the latest held-out loss, kept in the bar's postfix
    last = {}
    skipped = 0
    record = {"dataset_windows": len(samples), "validation_windows": len(vsamples),
              "machine": f"{platform.machine()}, {os.cpu_count()} cores, Warp device {wp.get_device()}, "
                         f"{time.strftime('%Y-%m-%d')}",
              "teacher_on_windows": data["manifest"].get("scores_on_windows", {})}
    snap_every = config.get("snapshot_every")

    def snapshot(step: int):
        save_checkpoint(out / "snapshots" / f"step-{step}.pt", copy.deepcopy(net).float(), {"step": step, "seed": config["seed"]})

    if snap_every and start == 0:   # a fresh curve: an earlier run's snapshots must not mix into it
        shutil.rmtree(out / "snapshots", ignore_errors=True)
        snapshot(0)
    for step in bar:
        batch, rng = draw_batch(samples, by_T, config["batch_size"], config["seed"], step)
        loss, parts = batch_loss(net, batch, data["rasters"], config["weights"], model, config["multi_starts"], rng,
                                 teacher, config.get("task_kicks", 0))
        opt.zero_grad()
        loss.backward()
        finite = torch.isfinite(loss) and all(p.grad is None or bool(torch.isfinite(p.grad).all()) for p in net.parameters())
        if finite:
            torch.nn.utils.clip_grad_norm_(net.parameters(), 10.0)
            for group in opt.param_groups:
                group["lr"] = learning_rate(config, step)
            opt.step()
        else:  # a rollout that blew up moves nothing (the step is logged with its non-finite loss)
            skipped += 1
        row = {"step": step, **parts, "val_loss": "", "val_task": ""}
        if vsamples and ((step + 1) % config["validate_every"] == 0 or step + 1 == config["steps"] or step == 0):
            bar.set_postfix_str(f"loss={parts['loss']:.4f}{val_shown}, validating on {len(vsamples)} windows")
            row["val_loss"], row["val_task"] = validate(net, vsamples, vdata["rasters"], config, model, teacher)
            val_shown = f", val_loss={row['val_loss']:.4f}, val_J={row['val_task']:.4f} (step {step})"
        writer.writerow(row)
        fh.flush()
        if tb is not None:
            for k, v in row.items():
                if k != "step" and v != "":
                    tb.add_scalar(f"train/{k}", float(v), step)
        bar.set_postfix_str(f"loss={parts['loss']:.4f}{val_shown}")
        last = row
        if snap_every and ((step + 1) % snap_every == 0 or step + 1 == config["steps"]):
            snapshot(step + 1)
        if (step + 1) % config["checkpoint_every"] == 0 or step + 1 == config["steps"]:
            # the shipped policy first (a float32 copy: converting the live float64 net would lose
            # bits), then the train state; a kill in between leaves meta_policy.pt one checkpoint
            # ahead, and --resume derives it from the train state again
            save_checkpoint(out / "meta_policy.pt", copy.deepcopy(net).float(),
                            {"step": step + 1, "seed": config["seed"], "train_wall_s": time.perf_counter() - t0,
                             "skipped_steps": skipped, "dataset_wall_s": data_s} | record)
            payload = {"format": "grlsnam-train-state/2", "version": __version__, "step": step + 1,
                       "train_config": json.loads(json.dumps(config)), "state_dict": net.state_dict(),
                       "optimizer": opt.state_dict(), "torch_rng": torch.get_rng_state()}
            tmp = ckpt.with_name(ckpt.name + ".tmp")
            torch.save(payload, tmp)
            os.replace(tmp, ckpt)
            saved["step"] = step + 1
    fh.close()
    if tb is not None:
        tb.close()
    plot_loss_curve(log_path, out / "loss_curve.png")
    return {"steps": config["steps"], "skipped_steps": skipped, "last": last, "wall_s": time.perf_counter() - t0,
            "dataset_wall_s": data_s,
            "samples": len(samples), "validation_samples": len(vsamples), **record}


def validate(net, vsamples, rasters, config, model, teacher: TeacherConfig = TeacherConfig()) -> tuple[float, float]:
    """The held-out loss (no multi-start term: it is random; the task term nominal, without kicks)
    and the held-out task objective J (its mean over every validation window, unweighted)."""
    weights = {k: v for k, v in config["weights"].items() if k != "multi"}
    losses, tasks, sizes = [], [], []
    net.eval()  # no dropout in the held-out loss
    with torch.no_grad():
        for i in range(0, len(vsamples), 64):
            batch = vsamples[i:i + 64]
            loss, parts = batch_loss(net, batch, rasters, weights, model, 0, np.random.default_rng(0), teacher)
            losses.append(float(loss))
            tasks.append(parts["task"])
            sizes.append(len(batch))
    net.train()
    return float(np.average(losses, weights=sizes)), float(np.average(tasks, weights=sizes))
