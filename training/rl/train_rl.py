"""``grlsnam train-rl``: the deep-RL baselines (PPO, SAC: Stable-Baselines3; TRPO: sb3-contrib) on
the batched StageNav VecEnv, on ``train``-family scenes only.

Output folder: ``checkpoint-N.zip`` (+ ``replay-N.pkl`` for SAC) and ``state.json`` naming them,
every ``checkpoint_every`` env-steps and on Ctrl-C (each file atomic; the state is written last, so
a kill between files leaves the previous checkpoint whole; ``--resume`` continues from it),
``learning_curve.csv`` (the evaluation on held-back train scenes before training and every
``eval.every`` env-steps, appended as it is made), ``best.zip`` + ``best.json`` (the earliest
policy with the best evaluation success, then SPL, and its record:
command, seed, time, environment settings, curve, sample-efficiency numbers of paper I.2),
``learning_curve.png`` and SB3's own ``sb3_log/progress.csv`` (a resumed run's in
``sb3_log/resumed-N/``). With ``"tensorboard_log": "DIR"`` in the config (a folder relative to the
output folder, or absolute; the ``[tensorboard]`` extra), SB3's log also goes to TensorBoard, in
``DIR/ALGO-CONTROL_N`` (SB3's naming: a fresh run takes the next N, a resumed run continues its own).
"""

from __future__ import annotations

import copy
import csv
import json
import os
import shutil
import time
from pathlib import Path

import numpy as np
from stable_baselines3.common.callbacks import BaseCallback
from tqdm import tqdm

from grlsnam import __version__, jsonio
from grlsnam.baselines.deep_rl import ALGOS, ENV_FIELDS, RL_STAGE, algo_class, rollout_policy
from grlsnam.navigation.local_loop import LocalConfig
from grlsnam.envs import CONTROLS, EnvConfig, ScenePool
from grlsnam.envs.vec_env import StageNavVecEnv
from grlsnam.errors import GrlsnamInputError, check_output_folder, is_int, is_number
from grlsnam.world.families import family_scenes
from grlsnam.world.grid_path import grid_reference_length
from grlsnam.navigation.metrics import normalised_auc, steps_to_threshold, success_summary

from .. import TENSORBOARD_EXTRA

CONFIG_DIR = Path(__file__).resolve().parent.parent / "configs" / "rl"
FORMAT = "grlsnam-rl/1"
CURVE_FIELDS = ("timesteps", "success_rate", "collision_rate", "mean_spl", "mean_steps", "wall_s")
SUCCESS_THRESHOLD = 0.5   # steps-to-threshold of I.2: first evaluation with >= 50 % success
KEYS = {"format", "total_timesteps", "n_envs", "seed", "scenes", "eval", "env", "algo_kwargs", "checkpoint_every"}
OPTIONAL_KEYS = {"tensorboard_log"}   # TensorBoard folder (relative to the output folder); absent or null: none
RESUME_FREE_KEYS = ("total_timesteps", "tensorboard_log")   # may change on --resume (they change no result)


def default_config(algo: str) -> Path:
    return CONFIG_DIR / f"{algo}.json"


def _int(cfg, key, lo, hi, where=""):
    v = cfg.get(key)
    if not is_int(v) or not lo <= v <= hi:
        raise GrlsnamInputError(f"{where}{key}", v, f"must be an integer in [{lo}, {hi}]")
    return int(v)


def validate_config(cfg) -> dict:
    """Every field checked, one line naming the first bad one."""
    if not isinstance(cfg, dict):
        raise GrlsnamInputError("config", type(cfg).__name__, "must be a JSON object")
    # the format first: a config of another version is refused as such, not by its first new key
    if "format" not in cfg:
        raise GrlsnamInputError("format", None, f"missing: an RL config says \"format\": {FORMAT!r}")
    if cfg["format"] != FORMAT:
        raise GrlsnamInputError("format", cfg["format"], f"this grlsnam reads RL configs of format {FORMAT!r} only")
    unknown = sorted(set(cfg) - KEYS - OPTIONAL_KEYS)
    if unknown:
        raise GrlsnamInputError(unknown[0], cfg[unknown[0]], f"unknown key; choose from {sorted(KEYS | OPTIONAL_KEYS)}")
    missing = sorted(KEYS - set(cfg))
    if missing:
        raise GrlsnamInputError(missing[0], None, "missing")
    check_tensorboard_log(cfg.get("tensorboard_log"))
    _int(cfg, "total_timesteps", 1, 10**9)
    _int(cfg, "n_envs", 1, 256)
    _int(cfg, "seed", 0, 2**31 - 1)
    _int(cfg, "checkpoint_every", 1, 10**9)
    for sect, keys in (("scenes", {"start", "n"}), ("eval", {"start", "n", "every"}),
                       ("env", {"action_repeat", "max_tokens", "token_radius", "t_max"})):
        d = cfg.get(sect)
        if not isinstance(d, dict):
            raise GrlsnamInputError(sect, d, "must be an object")
        bad = sorted(set(d) - keys)
        if bad:
            raise GrlsnamInputError(f"{sect}.{bad[0]}", d[bad[0]], f"unknown key; choose from {sorted(keys)}")
    _int(cfg["scenes"], "start", 0, 10**7, "scenes.")
    _int(cfg["scenes"], "n", 1, 10**6, "scenes.")
    _int(cfg["eval"], "start", 0, 10**7, "eval.")
    _int(cfg["eval"], "n", 1, 1000, "eval.")
    _int(cfg["eval"], "every", 1, 10**9, "eval.")
    s, e = cfg["scenes"], cfg["eval"]
    if e["start"] < s["start"] + s["n"] and s["start"] < e["start"] + e["n"]:
        raise GrlsnamInputError("eval.start", e["start"], "evaluation scenes must not overlap the training scenes")
    env = cfg["env"]
    for k in ("action_repeat", "max_tokens", "t_max"):
        if k in env:
            _int(env, k, 1, 10**6, "env.")
    if "token_radius" in env and (not is_number(env["token_radius"]) or env["token_radius"] <= 0):
        raise GrlsnamInputError("env.token_radius", env["token_radius"], "must be a number > 0")
    if not isinstance(cfg.get("algo_kwargs"), dict):
        raise GrlsnamInputError("algo_kwargs", cfg.get("algo_kwargs"), "must be an object of SB3 constructor arguments")
    return cfg


def check_tensorboard_log(value):
    """``tensorboard_log``: null (no TensorBoard) or a folder path, with the tensorboard package
    installed (SB3 writes it through torch's SummaryWriter)."""
    if value is None:
        return
    if not isinstance(value, str) or not value.strip():
        raise GrlsnamInputError("tensorboard_log", value, "must be a folder path (relative to the output folder) or null")
    from stable_baselines3.common import logger as sb3_logger

    if sb3_logger.SummaryWriter is None:   # SB3's own test of whether TensorBoard can be written
        raise GrlsnamInputError("tensorboard_log", value, f"needs the tensorboard package: {TENSORBOARD_EXTRA}")


def tensorboard_run_dir(out: Path, cfg: dict, algo: str, control: str, resumed: bool) -> Path | None:
    """Where this run's TensorBoard events go (None: no TensorBoard): SB3's ``NAME_N`` below the
    config's folder, a new N for a fresh run, the latest one for a resumed run."""
    if not cfg.get("tensorboard_log"):
        return None
    from stable_baselines3.common.utils import get_latest_run_id

    root = out / cfg["tensorboard_log"]   # an absolute path stays as it is
    name = f"{algo}-{control}"
    latest = get_latest_run_id(str(root), name)
    return root / f"{name}_{max(latest, 1) if resumed else latest + 1}"


def check_algo_kwargs(algo: str, kwargs: dict):
    """Every key must be a constructor argument of the algorithm (set by the config, not by us)."""
    import inspect

    params = set(inspect.signature(algo_class(algo).__init__).parameters) - {"self", "policy", "env", "seed", "device",
                                                                          "verbose", "tensorboard_log", "_init_setup_model"}
    for k, v in kwargs.items():
        if k not in params:
            raise GrlsnamInputError(f"algo_kwargs.{k}", v, f"not an argument of {algo.upper()}; choose from {sorted(params)}")


def load_config(path) -> dict:
    return validate_config(jsonio.read(path, "--config"))


def env_config(control: str, cfg: dict, train: bool = True) -> EnvConfig:
    """The StageNav settings of a run; ``train=False``: the evaluation's own episode limit rule."""
    env = dict(cfg["env"])
    t_max = env.pop("t_max", None)
    local = LocalConfig(t_max=t_max if train else None, stage=RL_STAGE)
    return EnvConfig(control=control, local=local, **env)


def _save_atomic(save, path: Path):
    """``save(tmp)`` (an SB3 model's ``save`` or ``save_replay_buffer``), then a rename onto ``path``."""
    tmp = path.with_name(path.stem + ".tmp" + path.suffix)
    save(str(tmp))
    os.replace(tmp, path)


def plot_learning_curve(rows: list[dict], out_png: Path, title: str) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(5.5, 3.2), dpi=110)
    x = [int(r["timesteps"]) for r in rows]
    ax.plot(x, [float(r["success_rate"]) for r in rows], "o-", label="success")
    ax.plot(x, [float(r["collision_rate"]) for r in rows], "s--", label="collision")
    ax.set_xlabel("env-steps (decisions)")
    ax.set_ylabel("rate on held-back train scenes")
    ax.set_ylim(-0.02, 1.02)
    ax.set_title(title)
    ax.legend(loc="best")
    fig.tight_layout()
    fig.savefig(out_png)
    plt.close(fig)
    return out_png


class RunCallback(BaseCallback):
    """Progress, periodic evaluation (learning curve, best policy) and checkpoints of an RLRun."""

    def __init__(self, run: "RLRun"):
        super().__init__()
        self.run = run

    def _on_step(self) -> bool:
        self.run.on_step(self.model)
        return True


def _score(row: dict) -> tuple:
    """Which evaluation is best: success first, then SPL, then fewer collisions (the earliest of
    equals wins)."""
    return (row["success_rate"], row["mean_spl"], -row["collision_rate"])


class RLRun:
    """One run's evaluation, best-policy and checkpoint bookkeeping in its output folder."""

    def __init__(self, algo: str, control: str, config: dict, out: Path, progress: bool, command: str | None):
        self.algo, self.control, self.cfg, self.out, self.command = algo, control, config, out, command
        self.eval_scenes = family_scenes("train", config["eval"]["n"], start=config["eval"]["start"])
        self.eval_cfg = env_config(control, config, train=False)
        self.method = f"{algo}-{control}"
        self.state_path = out / "state.json"
        self.curve_path = out / "learning_curve.csv"
        # the SPL references, once: the grid reference the shipped agents' curves were recorded with
        self.shortest = [grid_reference_length(sc) for sc in self.eval_scenes]
        self.rows: list[dict] = []
        self.best: dict | None = None   # {"row", "file"}: the best evaluation and its saved policy
        self.files: dict = {}           # the checkpoint files the state names
        self.wall0 = 0.0
        self.t_start = time.perf_counter()
        self.next_eval = config["eval"]["every"]
        self.next_ckpt = config["checkpoint_every"]
        self.bar = tqdm(total=config["total_timesteps"], desc=f"train-rl {self.method}", unit="step",
                        disable=not progress)

    def wall(self) -> float:
        return self.wall0 + time.perf_counter() - self.t_start

    def evaluate(self, model):
        recs = rollout_policy(model, self.eval_scenes, self.eval_cfg, range(len(self.eval_scenes)), self.method)
        row = {"timesteps": int(model.num_timesteps), **success_summary(recs, self.shortest),
               "mean_steps": float(np.mean([r["steps"] for r in recs])), "wall_s": round(self.wall(), 1)}
        self.rows.append(row)
        new = not self.curve_path.exists()
        with open(self.curve_path, "a", newline="") as fh:
            w = csv.DictWriter(fh, fieldnames=CURVE_FIELDS)
            if new:
                w.writeheader()
            w.writerow(row)
        if self.best is None or _score(row) > _score(self.best["row"]):
            name = f"best-{row['timesteps']}.zip"
            _save_atomic(model.save, self.out / name)
            self.best = {"row": row, "file": name}
            self.publish_best()
        self.bar.set_postfix(success=f"{row['success_rate']:.2f}", collision=f"{row['collision_rate']:.2f}")
        return row

    def publish_best(self):
        """best.zip + best.json from the best evaluation's saved policy."""
        tmp = self.out / "best.tmp.zip"
        shutil.copyfile(self.out / self.best["file"], tmp)
        os.replace(tmp, self.out / "best.zip")
        jsonio.write(self.out / "best.json", self.record())

    def record(self) -> dict:
        env = self.eval_cfg
        steps = [r["timesteps"] for r in self.rows]
        succ = [r["success_rate"] for r in self.rows]
        return {"format": "grlsnam-rl-policy/1", "method": self.method, "algo": self.algo, "control": self.control,
                "version": __version__, "seed": self.cfg["seed"], "config": self.cfg, "command": self.command,
                "env": {k: getattr(env, k) for k in ENV_FIELDS},
                "train_t_max": self.cfg["env"].get("t_max"), "train_scenes": self.cfg["scenes"],
                "eval_scenes": self.cfg["eval"], "best": self.best["row"] if self.best else None,
                "timesteps": steps[-1] if steps else 0,
                "wall_s": round(self.wall(), 1), "written": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
                "curve": self.rows,
                "sample_efficiency": {"normalised_auc": normalised_auc(steps, succ) if steps else None,
                                      "steps_to_50pct": steps_to_threshold(steps, succ, SUCCESS_THRESHOLD)}}

    def checkpoint(self, model):
        n = int(model.num_timesteps)
        files = {"model": f"checkpoint-{n}.zip"}
        _save_atomic(model.save, self.out / files["model"])
        if self.algo == "sac":
            files["replay"] = f"replay-{n}.pkl"
            _save_atomic(model.save_replay_buffer, self.out / files["replay"])
        jsonio.write(self.state_path, {"timesteps": n, "files": files, "best": self.best, "rows": self.rows,
                                       "wall_s": self.wall(), "algo": self.algo, "control": self.control,
                                       "config": self.cfg})
        self.files = files
        self.prune()

    def prune(self):
        """Drop checkpoint and best files the state no longer names (older generations, or ones
        from evaluations after the checkpoint a resume went back to)."""
        keep = set(self.files.values()) | ({self.best["file"]} if self.best else set())
        for pattern in ("checkpoint-*.zip", "replay-*.pkl", "best-*.zip"):
            for f in self.out.glob(pattern):
                if f.name not in keep:
                    f.unlink()

    def on_step(self, model):
        n = int(model.num_timesteps)
        self.bar.n = min(n, self.bar.total)
        self.bar.refresh()
        if n >= self.next_eval:
            self.evaluate(model)
            self.next_eval = (n // self.cfg["eval"]["every"] + 1) * self.cfg["eval"]["every"]
        if n >= self.next_ckpt:
            self.checkpoint(model)
            self.next_ckpt = (n // self.cfg["checkpoint_every"] + 1) * self.cfg["checkpoint_every"]

    def restore(self, state: dict):
        """Go back to the checkpoint ``state`` names: its curve rows, best policy and wall time."""
        done = int(state["timesteps"])
        self.rows, self.best, self.wall0, self.files = state["rows"], state["best"], state["wall_s"], state["files"]
        with open(self.curve_path, "w", newline="") as fh:   # rows after the checkpoint are replayed
            w = csv.DictWriter(fh, fieldnames=CURVE_FIELDS)
            w.writeheader()
            w.writerows(self.rows)
        self.prune()
        if self.best:
            self.publish_best()
        self.next_eval = (done // self.cfg["eval"]["every"] + 1) * self.cfg["eval"]["every"]
        self.next_ckpt = (done // self.cfg["checkpoint_every"] + 1) * self.cfg["checkpoint_every"]


class RunInterrupted(KeyboardInterrupt):
    """Ctrl-C during :func:`train_rl`: a checkpoint of the first ``timesteps`` env-steps is in ``out``."""

    def __init__(self, timesteps: int, out: Path):
        super().__init__(timesteps, out)
        self.timesteps, self.out = timesteps, out


STALE = ("learning_curve.csv", "best.zip", "best.json", "state.json", "learning_curve.png")


def train_rl(algo: str, control: str, config: dict, out_dir, resume: bool = False, progress: bool = True,
             command: str | None = None) -> dict:
    """Train (or with ``resume`` continue) one run; returns its summary. Every input is checked
    before the output folder is touched."""
    if algo not in ALGOS:
        raise GrlsnamInputError("--algo", algo, f"unknown algorithm; choose from {list(ALGOS)}")
    if control not in CONTROLS:
        raise GrlsnamInputError("--control", control, f"unknown control; choose from {list(CONTROLS)}")
    validate_config(config)
    check_algo_kwargs(algo, config["algo_kwargs"])
    out = check_output_folder("--out", out_dir)
    import torch

    # one thread per run: SAC's small per-step updates spend more time in thread hand-offs than in
    # arithmetic on two threads, and side-by-side runs (sweep-rl) would oversubscribe the cores
    torch.set_num_threads(1)
    cls = algo_class(algo)
    cfg = config
    env = StageNavVecEnv(ScenePool.family_range("train", cfg["scenes"]["start"], cfg["scenes"]["n"]),
                         env_config(control, cfg), n_envs=cfg["n_envs"], seed=cfg["seed"], method=f"{algo}-{control}")
    state_path = out / "state.json"
    state = jsonio.read(state_path, "state.json") if resume and state_path.is_file() else None
    if state is not None:
        if (state.get("algo"), state.get("control")) != (algo, control):
            raise GrlsnamInputError("--resume", str(out), f"holds a {state.get('algo')}-{state.get('control')} run, "
                                                          f"not {algo}-{control}")
        same = {k: v for k, v in json.loads(json.dumps(cfg)).items() if k not in RESUME_FREE_KEYS}
        if {k: v for k, v in (state.get("config") or {}).items() if k not in RESUME_FREE_KEYS} != same:
            raise GrlsnamInputError("--resume", str(out), "was written with another config (only total_timesteps "
                                                          "and tensorboard_log may change)")
        model = cls.load(str(out / state["files"]["model"]), env=env, device="cpu")
        if "replay" in state["files"]:
            model.load_replay_buffer(str(out / state["files"]["replay"]))
        done = int(state["timesteps"])
        # a resumed run draws new episodes and exploration noise, not the run's first ones again
        model.set_random_seed(cfg["seed"] + done)
    else:
        try:
            # a copy: SB3 writes into the dicts it is given (SAC adds use_sde to policy_kwargs)
            model = cls("MlpPolicy", env, seed=cfg["seed"], device="cpu", verbose=0, **copy.deepcopy(cfg["algo_kwargs"]))
        except (TypeError, ValueError, AssertionError) as exc:
            raise GrlsnamInputError("algo_kwargs", cfg["algo_kwargs"], f"refused by {algo.upper()}: {exc}") from None
    out.mkdir(parents=True, exist_ok=True)
    run = RLRun(algo, control, cfg, out, progress, command)
    if state is not None:
        run.restore(state)
    else:   # a fresh run: nothing of an earlier one in this folder may pass for its own
        for stale in STALE:
            (out / stale).unlink(missing_ok=True)
        run.prune()
    from stable_baselines3.common.logger import Logger, make_output_format

    log_dir = out / "sb3_log" / (f"resumed-{int(model.num_timesteps)}" if state is not None else "")
    formats = [make_output_format("csv", str(log_dir))]
    tb_dir = tensorboard_run_dir(out, cfg, algo, control, resumed=state is not None)
    if tb_dir is not None:
        formats.append(make_output_format("tensorboard", str(tb_dir)))
    model.set_logger(Logger(str(log_dir), formats))
    remaining = cfg["total_timesteps"] - int(model.num_timesteps)
    try:
        if state is None:   # the untrained policy is the curve's first point: what training adds starts there
            run.evaluate(model)
        if remaining > 0:
            model.learn(remaining, callback=RunCallback(run), reset_num_timesteps=state is None)
        if run.rows[-1]["timesteps"] < model.num_timesteps:
            run.evaluate(model)
    except KeyboardInterrupt:
        run.checkpoint(model)
        run.bar.close()
        model.logger.close()   # flushes the TensorBoard events (and the CSV)
        raise RunInterrupted(int(model.num_timesteps), out) from None
    run.checkpoint(model)
    run.publish_best()
    run.bar.close()
    model.logger.close()
    plot_learning_curve(run.rows, out / "learning_curve.png", f"{algo.upper()}-{control}")
    summary = run.record()
    return {k: summary[k] for k in ("method", "timesteps", "wall_s", "best", "sample_efficiency")}
