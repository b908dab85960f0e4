"""The offline dataset of Algorithm 2: windows from ``train``-family scenes (never ``test-*``),
solved by the teacher (:mod:`training.teacher`), not copied from the navigator.

1. The online navigator (constant policy of E.2) runs on the scenes, a third of them at each
   sensing-noise level of ``noise_levels`` (Table 6 levels: sensing noise sigma and velocity kicks
   sigma; every generator at every level), only to visit realistic states. Every ``stride`` steps of every episode (successful or
   not) a window is cut: the state (q0, p0), the stage path's point ``lead`` m ahead (the target
   x*), the clearance the sensed passage allows there, the circles its physics had (sensed,
   possibly noisy) and the true circles near it.
2. The student's input is what the navigator would see there: the E.8 tokens of
   ``grlsnam.navigation.meta_policy.build_tokens`` (the same builder the navigator calls) on the sensed
   circles, the walls, the stage exit and the noise level.
3. The teacher optimises zeta on the true map; its rollout gives q_ref, v_ref and its zeta gives
   (beta, lambda, mu, u_f)_ref, and alpha_ref per obstacle token (the alpha of the true circle
   the token was sensed from; none for walls and false positives).

Deterministic by seed; saved with a manifest (config, scenes, counts, the teacher's and the
constant policy's scores on these windows, version).
"""

from __future__ import annotations

import functools
import hashlib
import json
import os
import pickle
from dataclasses import asdict, dataclass, field, fields
from pathlib import Path

import numpy as np
import torch
import warp as wp

from grlsnam import __version__
from grlsnam import physics as ph
from grlsnam.physics.bridge import STATE_INPUTS
from grlsnam.errors import GrlsnamInputError, require_ints
from grlsnam.intervals import bootstrap_mean, bootstrap_stat, wilson
from grlsnam.world.families import GENERATOR_ORDER, family_scenes
from grlsnam.navigation.adaptation import AdaptationConfig
from grlsnam.navigation.meta_policy import CIRCLE, Tokens, state_tokens
from grlsnam.navigation.navigator import Navigator, NavigatorConfig, world_raster
from grlsnam.navigation.sensing import MapUncertainty, SensingNoise
from grlsnam.navigation.stages import StageConfig

from .teacher import TeacherConfig, solve

FORMAT = "grlsnam-dataset/2"
MATCH_RADIUS = 0.35     # m: a sensed circle is the true circle whose centre is this close
# the stage planner of the windows' navigator runs (no tentative plans) and their adaptation (the
# noise-free boxes at every noise level): the rules of the runs the shipped checkpoints' windows came from
COLLECTION_STAGE = StageConfig(margin=0.05, tentative_plans=False)
COLLECTION_ADAPTATION = AdaptationConfig(noise_boxes=False)


@dataclass(frozen=True)
class DatasetConfig:
    n_scenes: int = 24
    first_scene: int = 0          # train-family index of the first scene
    family: str = "train"
    generators: tuple = GENERATOR_ORDER
    stride: int = 15
    noise_levels: tuple = (0.0, 0.05, 0.1)
    max_obstacles: int = 16       # token cap (the network's max_obstacles)
    seed: int = 0
    teacher: dict = field(default_factory=dict)   # TeacherConfig fields

    def __post_init__(self):
        object.__setattr__(self, "generators", tuple(self.generators))
        object.__setattr__(self, "noise_levels", tuple(float(v) for v in self.noise_levels))
        require_ints(self, "dataset", ("n_scenes", "stride", "max_obstacles"))
        require_ints(self, "dataset", ("first_scene", "seed"), minimum=0)
        if self.family.startswith("test"):
            raise GrlsnamInputError("dataset.family", self.family, "training never uses test-* scenes")
        if not self.noise_levels or any(not np.isfinite(v) or not 0 <= v <= 1 for v in self.noise_levels):
            raise GrlsnamInputError("dataset.noise_levels", self.noise_levels, "need levels in [0, 1]")
        if not isinstance(self.teacher, dict):
            raise GrlsnamInputError("dataset.teacher", self.teacher, "must be an object of teacher settings")
        unknown = set(self.teacher) - {f.name for f in fields(TeacherConfig)}
        if unknown:
            raise GrlsnamInputError("dataset.teacher", sorted(unknown)[0], "unknown teacher setting")
        TeacherConfig(**self.teacher)  # validates


def dataset_config(raw: dict, field_name: str = "dataset") -> DatasetConfig:
    """A :class:`DatasetConfig` from a config's JSON object, with one-line errors."""
    if not isinstance(raw, dict):
        raise GrlsnamInputError(field_name, raw, "must be an object")
    unknown = set(raw) - {f.name for f in fields(DatasetConfig)}
    if unknown:
        raise GrlsnamInputError(f"{field_name}.{sorted(unknown)[0]}", raw[sorted(unknown)[0]], "unknown key")
    try:
        return DatasetConfig(**raw)
    except TypeError as exc:
        raise GrlsnamInputError(field_name, raw, str(exc)) from None


class _WindowRecorder:
    """``on_step`` hook of the navigator. ``stage=False``: every ``stride`` steps, each active
    robot's window with the target ``lead`` m ahead on the stage path; ``stage=True``: one window
    at each stage entry, with the stage exit as target (Table 2's stage-level tasks)."""

    def __init__(self, nav: Navigator, stride: int, lead: float, noise: float, scene_ids: list, stage: bool = False):
        self.nav, self.stride, self.lead, self.noise, self.scene_ids = nav, stride, lead, noise, scene_ids
        self.stage = stage
        self.windows = []
        self.seen = np.full(nav.B, -1)

    def __call__(self, t, nav: Navigator, active):
        index = np.array([sm.stage.index if sm.stage is not None else -1 for sm in nav.stages])
        pick = (index != self.seen) & (index >= 0) if self.stage else np.full(nav.B, (t - 1) % self.stride == 0)
        self.seen = index
        if not (pick & active).any():
            return
        st = nav.sim.state.numpy()
        start_clear = ph.min_clearance(nav.model, nav.truth, nav.sim.state).astype(np.float64)
        m_target = nav.clearance_target(st["center"].astype(np.float64))
        for b in np.nonzero(active & pick)[0]:
            sm = nav.stages[b]
            if sm.stage is None or not sm.stage.feasible or start_clear[b] <= 0.01:
                continue  # no plan on the known map (straight at the goal), or already in contact
            center = st["center"][b].astype(np.float64)
            target = sm.stage.exit.copy() if self.stage else sm.waypoint(center, self.lead)
            if not self.stage and np.linalg.norm(target - center) > self.lead + 0.3:
                continue  # off the planned path (just re-planned): no window
            ids = nav.slots.slot_list(b)
            sensed = nav.beliefs[b].known[ids] if ids else np.zeros((0, 3))
            self.windows.append({
                "scene": self.scene_ids[b], "step": int(t), "noise": self.noise,
                "q0": {k: st[k][b].astype(np.float64) for k in STATE_INPUTS},
                "target": target,
                "exit": sm.stage.exit.copy(),
                "m_target": float(m_target[b]),
                "sensed_circles": sensed.copy(),
            })


def _true_circles(scene, center, cap: int) -> np.ndarray:
    c = scene.obstacles
    if not len(c):
        return np.zeros((0, 3))
    d = np.linalg.norm(c[:, :2] - center, axis=1) - c[:, 2]
    return c[np.argsort(d, kind="stable")[:cap]].copy()


def _match(sensed: np.ndarray, true: np.ndarray) -> np.ndarray:
    """Index into ``true`` of each sensed circle (-1: a false positive or too far off)."""
    if not len(sensed) or not len(true):
        return np.full(len(sensed), -1, dtype=np.int64)
    d = np.linalg.norm(sensed[:, None, :2] - true[None, :, :2], axis=2)
    j = np.argmin(d, axis=1)
    return np.where(d[np.arange(len(sensed)), j] <= MATCH_RADIUS, j, -1).astype(np.int64)


def window_tokens(window: dict, scene, max_tokens: int | None = None):
    """The student's input at a window: the navigator's own token builder on the recorded state,
    the circles its physics had, the stage exit, the walls and the noise level."""
    q0 = window["q0"]
    return state_tokens(q0["center"], q0["p_center"], q0["scale"], q0["psi"], scene.robot.mass_center, window["exit"],
                        window["sensed_circles"], bounds=scene.bounds, noise_sigma=window["noise"], max_tokens=max_tokens)


def circle_token_pairs(sample: dict, n_tokens: int) -> list[tuple[int, int]]:
    """(token j, true circle k) for the first ``n_tokens`` tokens of a sample that were sensed from a
    true circle; a circle sensed as two tokens pairs with the first (nearer) one only."""
    pairs, taken = [], set()
    for j, k in enumerate(np.asarray(sample["token_true_index"], dtype=np.int64)[:n_tokens]):
        if k >= 0 and int(k) not in taken:
            taken.add(int(k))
            pairs.append((j, int(k)))
    return pairs


def sample_tokens(sample: dict) -> Tokens:
    """The stored tokens of a dataset sample (window) as :class:`Tokens`."""
    t = sample["tokens"]
    return Tokens(np.asarray(t["obstacles"]).reshape(-1, 5), np.asarray(t["robot"]), np.asarray(t["goal"]))


def collect_windows(config: DatasetConfig, progress: bool = False, scenes=None, stage: bool = False,
                    t_max: int | None = None):
    """Navigator runs on the scenes (the config's family scenes unless given; one batch per noise
    level) -> windows, scenes, rasters. ``stage``: one window per stage entry (target: its exit)."""
    tcfg = TeacherConfig(**config.teacher)
    if scenes is None:
        scenes = family_scenes(config.family, config.n_scenes, generators=config.generators, start=config.first_scene)
    windows = []
    levels = config.noise_levels
    # scene i uses generator i % 3: cycle the noise level by i // 3 so that every generator is
    # seen at every level (i % 3 would tie each level to one generator)
    n_gen = max(1, len(config.generators))
    for li, sigma in enumerate(levels):
        idx = [i for i in range(len(scenes)) if (i // n_gen) % len(levels) == li]
        if not idx:
            continue
        # the map at face value (MapUncertainty.off()), the stage planner's 5 cm passage margin
        # without tentative plans and the noise-free adaptation boxes, as when the shipped
        # checkpoints' windows were collected: their records stay reproducible.
        # (Whether windows with the suites' rules train a better network is not measured on today's
        # code; docs/training.md, "Robustness".)
        nav = Navigator([scenes[i] for i in idx],
                        NavigatorConfig(noise=SensingNoise.from_level(sigma), velocity_noise=sigma, t_max=t_max,
                                        mapping=MapUncertainty.off(), stage=COLLECTION_STAGE,
                                        adaptation=COLLECTION_ADAPTATION),
                        seeds=[config.seed * 1000 + i for i in idx])
        rec = _WindowRecorder(nav, config.stride, tcfg.lead, sigma, idx, stage=stage)
        nav.run(progress=progress, on_step=rec, desc="dataset: constant-policy runs")
        windows += rec.windows
    windows.sort(key=lambda w: (w["scene"], w["step"]))
    rasters = [world_raster(s, true_map=True) for s in scenes]
    for w in windows:
        scene = scenes[w["scene"]]
        w["raster"] = w["scene"]
        w["true_circles"] = _true_circles(scene, w["q0"]["center"], tcfg.max_true_obstacles)
        tok = window_tokens(w, scene, config.max_obstacles)
        w["tokens"] = {"obstacles": tok.obstacles, "robot": tok.robot, "goal": tok.goal}
        match = np.full(len(tok.obstacles), -1, dtype=np.int64)
        circ = tok.obstacles[:, 4] == CIRCLE
        match[circ] = _match(w["sensed_circles"][tok.circle_order], w["true_circles"])
        w["token_true_index"] = match
    return windows, scenes, rasters


def build(config: DatasetConfig = DatasetConfig(), progress: bool = False) -> dict:
    tcfg = TeacherConfig(**config.teacher)
    windows, scenes, rasters = collect_windows(config, progress)
    model = ph.RingModel(scenes[0].robot, wp.float64)
    sol = solve(model, windows, rasters, tcfg, progress=progress) if windows else None
    samples = []
    for i, w in enumerate(windows):
        zeta, traj = sol["zeta"][i], sol["trajectory"][i]
        idx = w["token_true_index"]
        alpha_tok = np.where(idx >= 0, zeta["alpha"][np.maximum(idx, 0)] if len(zeta["alpha"]) else 0.0, np.nan)
        samples.append({
            "scene": scenes[w["scene"]].name, "step": w["step"], "noise": w["noise"], "raster": w["raster"],
            "T": tcfg.horizon, "q0": w["q0"], "target": w["target"], "m_target": w["m_target"],
            "true_circles": w["true_circles"], "sensed_circles": w["sensed_circles"], "tokens": w["tokens"],
            "token_true_index": idx,
            "q_ref": {k: traj[k][1:] for k in ("center", "theta", "scale")},
            "v_ref": traj["p_center"][1:] / model.params.mass_center,
            "coeff_ref": {k: zeta[k] for k in ("beta", "lam", "mu", "port")} | {"alpha": zeta["alpha"],
                                                                                  "alpha_tokens": alpha_tok},
            "teacher_success": bool(sol["teacher"]["success"][i]), "constant_success": bool(sol["constant"]["success"][i]),
        })
    score = {}
    if sol is not None:
        for name in ("teacher", "constant"):
            r = sol[name]
            score[name] = {"success": float(np.mean(r["success"])), "objective": float(np.mean(r["J"])),
                           "final_distance": float(np.mean(r["final_distance"])),
                           "closest_distance": float(np.mean(r["closest_distance"])),
                           "min_clearance": float(np.mean(r["min_clearance"])),
                           "penetrating_windows": int(np.sum(r["min_clearance"] <= 0))}
            if tcfg.kick_samples > 0:   # the objective the teacher solved: the mean over the kicked rollouts
                score[name]["objective_under_kicks"] = float(np.mean(r["J_solved"]))
    manifest = {"format": FORMAT, "version": __version__, "code": code_digest(), "family": config.family,
                "config": asdict(config),
                "teacher": asdict(tcfg), "scenes": [s.name for s in scenes], "windows": len(windows),
                "samples": len(samples), "scores_on_windows": score}
    return {"manifest": manifest, "samples": samples, "rasters": [list(r) for r in rasters]}


def _to_torch(obj):
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, np.ndarray):
        return torch.from_numpy(np.ascontiguousarray(obj))
    if isinstance(obj, dict):
        return {k: _to_torch(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_to_torch(v) for v in obj]
    return obj


def _to_numpy(obj):
    if isinstance(obj, torch.Tensor):
        return obj.numpy()
    if isinstance(obj, dict):
        return {k: _to_numpy(v) for k, v in obj.items()}
    if isinstance(obj, list):
        return [_to_numpy(v) for v in obj]
    return obj


def save(dataset: dict, out_dir) -> Path:
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    tmp = out / "samples.pt.tmp"
    torch.save(_to_torch({"samples": dataset["samples"], "rasters": dataset["rasters"]}), tmp)
    os.replace(tmp, out / "samples.pt")
    tmp = out / "manifest.json.tmp"
    tmp.write_text(json.dumps(dataset["manifest"], indent=1) + "\n")
    os.replace(tmp, out / "manifest.json")
    return out


@functools.lru_cache(maxsize=1)
def code_digest() -> str:
    """A digest of the source that makes a dataset: the library and kernels (the navigator's runs
    the windows come from, the physics) and this module and the teacher. A saved dataset is reused
    only when it was built by the very same code (the package version alone did not change when
    the navigator did, and a stale dataset passed for a new one)."""
    root = Path(__file__).resolve().parent.parent
    files = sorted([*(root / "grlsnam").rglob("*.py"), *(root / "warp_kernels").rglob("*.py"),
                    root / "training" / "dataset.py", root / "training" / "teacher.py"])
    h = hashlib.sha256()
    for f in files:
        h.update(f.relative_to(root).as_posix().encode())
        h.update(f.read_bytes())
    return h.hexdigest()[:16]


def load_or_build(out_dir, config: DatasetConfig, progress: bool = False) -> dict:
    """The dataset saved in ``out_dir`` if it was built from this very config by this very code
    (:func:`code_digest`); else built and saved."""
    man = Path(out_dir) / "manifest.json"
    if man.exists():
        data = load(out_dir)
        m = data["manifest"]
        if (m.get("config") == json.loads(json.dumps(asdict(config))) and m.get("version") == __version__
                and m.get("code") == code_digest()):
            return data
    data = build(config, progress=progress)
    save(data, out_dir)
    return data


def load(out_dir) -> dict:
    out = Path(out_dir)
    try:
        manifest = json.loads((out / "manifest.json").read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise GrlsnamInputError("dataset", str(out), f"cannot read manifest.json ({type(exc).__name__})") from None
    if manifest.get("format") != FORMAT:
        raise GrlsnamInputError("dataset.format", manifest.get("format"), f"expected {FORMAT!r}")
    try:
        payload = _to_numpy(torch.load(out / "samples.pt", weights_only=True))
        samples, rasters = payload["samples"], payload["rasters"]
    except (OSError, RuntimeError, EOFError, pickle.UnpicklingError, KeyError, TypeError) as exc:
        raise GrlsnamInputError("dataset", str(out), f"cannot read samples.pt ({type(exc).__name__})") from None
    rasters = [(np.asarray(r[0]), np.asarray(r[1]), float(r[2])) for r in rasters]
    return {"manifest": manifest, "samples": samples, "rasters": rasters}


def _with_interval(values) -> dict:
    """The mean of ``values`` (one per window) and its 95 % percentile-bootstrap interval over them."""
    return {"mean": float(np.mean(values)), "interval": bootstrap_mean(values)}


def _pooled(per_window) -> dict:
    """The mean over every value of every window (a window holds several: its circles, its tokens)
    and its 95 % interval with the windows resampled, not the values: a window's values go together."""
    rows = np.array([[np.sum(v), len(v)] for v in per_window], dtype=np.float64).reshape(-1, 2)
    ratio = lambda r: r[:, 0].sum() / r[:, 1].sum()  # noqa: E731
    return {"mean": float(ratio(rows)), "interval": bootstrap_stat(rows, ratio)}


def summary(data: dict) -> dict:
    """The teacher's scores and mean coefficients of a dataset (what docs/training.md quotes), each
    mean with its 95 % bootstrap interval over the windows and each share with its Wilson interval."""
    s = data["samples"]
    per_window = [np.asarray(x["coeff_ref"]["alpha"], dtype=np.float64) for x in s]
    alpha = np.concatenate(per_window) if s else np.zeros(0)
    coeff = {k: _with_interval([x["coeff_ref"][k] for x in s]) for k in ("beta", "lam", "mu", "port")} if s else {}
    if len(alpha):
        coeff |= {"alpha": _pooled(per_window), "alpha_median": float(np.median(alpha))}
    from grlsnam.coefficients import near_bound

    at_bound = {}
    for k in ("beta", "lam", "mu", "port") if s else ():
        flags = near_bound(k, [x["coeff_ref"][k] for x in s])
        at_bound[k] = {"share": float(np.mean(flags)), "interval": wilson(int(np.sum(flags)), len(flags))}
    # the teacher's alpha of circle tokens by the token's surface distance (10th, 50th, 90th percentile)
    a_tok, dist = [], []
    for x in s:
        a = np.asarray(x["coeff_ref"]["alpha_tokens"], dtype=np.float64)
        ok = np.isfinite(a)
        a_tok.append(a[ok])
        dist.append(np.asarray(x["tokens"]["obstacles"]).reshape(-1, 5)[: len(a)][ok, 3])
    per_sample = a_tok
    a_tok = np.concatenate(a_tok) if a_tok else np.zeros(0)
    dist = np.concatenate(dist) if dist else np.zeros(0)
    bands = {}
    for lo, hi in ((0.0, 0.3), (0.3, 0.6), (0.6, 1.0), (1.0, np.inf)):
        m = (dist >= lo) & (dist < hi)
        if m.any():
            bands[f"{lo}-{hi} m"] = {"tokens": int(m.sum()), "p10_p50_p90": np.percentile(a_tok[m], [10, 50, 90]).tolist()}
    # the teacher's mean coefficients at each sensing-noise level of the windows (a teacher that
    # optimises under the levels' kicks answers them with more friction and stiffer barriers)
    by_noise = {}
    for sigma in sorted({float(x["noise"]) for x in s}):
        at = [i for i, x in enumerate(s) if float(x["noise"]) == sigma]
        part = [s[i] for i in at]
        a = [per_sample[i] for i in at]   # the finite token alphas, as above, window by window
        by_noise[str(sigma)] = {"windows": len(part), **{k: _with_interval([x["coeff_ref"][k] for x in part])
                                                         for k in ("beta", "mu", "port")},
                                "alpha_tokens": _pooled(a) if sum(map(len, a)) else None}
    return {"windows": len(s), "scores_on_windows": data["manifest"].get("scores_on_windows"), "teacher_mean": coeff,
            "teacher_within_1pct_of_a_bound": at_bound, "teacher_alpha_by_distance": bands,
            "teacher_mean_by_noise": by_noise}


def policy_fit(data: dict, checkpoint) -> dict:
    """How a trained network's proposals on a dataset's tokens relate to the teacher's: mean (with
    its 95 % bootstrap interval over the windows), spread and correlation per coefficient (alpha in log space, circle tokens the teacher solved),
    and the fraction of outputs within 1 % of a bound of the box."""
    from grlsnam.coefficients import near_bound
    from grlsnam.learning.meta_policy_net import load_checkpoint, tokens_to_tensors

    net, _ = load_checkpoint(checkpoint)
    s = data["samples"]
    toks = [sample_tokens(x) for x in s]
    cap = net.config.max_obstacles
    with torch.no_grad():
        ob, mask, robot, goal = tokens_to_tensors(toks, cap)
        out = {k: v.numpy().astype(np.float64) for k, v in net(ob, mask, robot, goal).items()}
    res, near = {}, []
    for k in ("beta", "lam", "mu", "port"):
        ref = np.array([x["coeff_ref"][k] for x in s])
        res[k] = {"mean": float(out[k].mean()), "interval": bootstrap_mean(out[k]), "std": float(out[k].std()),
                  "teacher_mean": float(ref.mean()), "teacher_interval": bootstrap_mean(ref),
                  "teacher_std": float(ref.std()), "correlation": float(np.corrcoef(out[k], ref)[0, 1])}
        near.append(out[k])
    m = mask.numpy()
    ref = np.full(m.shape, np.nan)
    for b, x in enumerate(s):
        a = np.asarray(x["coeff_ref"]["alpha_tokens"], dtype=np.float64)[:cap]
        ref[b, : len(a)] = a
    ok = m & np.isfinite(ref)
    res["alpha"] = {"mean": float(out["alpha"][m].mean()),
                    "interval": _pooled([a[k] for a, k in zip(out["alpha"], m)])["interval"],   # window by window
                    "std": float(out["alpha"][m].std()),
                    "correlation_log": float(np.corrcoef(np.log(out["alpha"][ok]), np.log(ref[ok]))[0, 1])}
    flags = [near_bound(k, v) for k, v in zip(("beta", "lam", "mu", "port"), near)] + [near_bound("alpha", out["alpha"][m])]
    res["fraction_within_1pct_of_a_bound"] = float(np.mean(np.concatenate(flags)))
    return res


def main(argv=None) -> int:
    """python -m training.dataset DIR [--policy CKPT]: summarise a built dataset."""
    import argparse
    import sys

    ap = argparse.ArgumentParser(description="Summarise a dataset built by grlsnam train: its windows, the teacher's "
                                             "coefficients by noise level and its scores against the constant policy.")
    ap.add_argument("folder", help="a dataset folder, e.g. results/train/dataset")
    ap.add_argument("--policy", help="a meta-policy checkpoint to compare with the teacher on these windows")
    a = ap.parse_args(argv)
    try:
        data = load(a.folder)
        out = summary(data) | ({"policy_fit": policy_fit(data, a.policy)} if a.policy else {})
    except GrlsnamInputError as exc:
        print(f"training.dataset: error: {exc}", file=sys.stderr)
        return 2
    print(json.dumps(out, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
