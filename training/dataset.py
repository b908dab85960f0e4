"""The offline dataset of Algorithm 2, produced by the "offline solver": the online-adapted
navigator's *successful* runs on ``train``-family scenes (never ``test-*``).

Every ``stride`` steps of a successful episode becomes a sample: the obstacles the physics used
then (sensed only), the tokens of E.8, the start state (q0, p0), a horizon T in {2..6}, and the
references that followed — q_ref, v_ref over T steps — with the adapted coefficients averaged over
that window ((alpha, beta, lambda, mu, port)_ref) and the waypoint the navigator pulled towards.
Deterministic by seed; saved with a manifest (generator, seeds, counts, version).
"""

from __future__ import annotations

import json
import os
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import torch

from grlsnam import __version__
from grlsnam.families import family_scenes
from grlsnam.meta_policy import build_tokens
from grlsnam.navigator import NavigatorConfig, Navigator

FORMAT = "grlsnam-dataset/1"
STATE_KEYS = ("center", "theta", "scale", "psi", "p_center", "p_theta", "p_scale", "p_psi")


@dataclass(frozen=True)
class DatasetConfig:
    n_scenes: int = 12
    first_scene: int = 0          # train-family index of the first scene
    generators: tuple = ("gates", "clutter", "sine-corridor")
    stride: int = 10
    horizons: tuple = (2, 3, 4, 5, 6)
    max_obstacles: int = 16
    seed: int = 0


class _Recorder:
    def __init__(self, nav: Navigator):
        self.frames = [[] for _ in range(nav.B)]

    def __call__(self, t, nav: Navigator, active):
        st = nav.sim.state.numpy()
        goals = nav.controls.goal.numpy()
        for b in np.nonzero(active)[0]:
            ids = nav.slot_list(b)
            circles = nav.beliefs[b].known[ids] if ids else np.zeros((0, 3))
            self.frames[b].append({
                "state": {k: st[k][b].astype(np.float64) for k in STATE_KEYS},
                "beta": float(nav.beta[b]), "lam": float(nav.lam[b]), "mu": float(nav.mu[b]),
                "port": float(nav.port[b]), "alpha": nav.alpha_of(b, ids),
                "ids": list(ids), "circles": circles.copy(), "goal": goals[b].astype(np.float64),
            })


def build(config: DatasetConfig = DatasetConfig(), progress: bool = False) -> dict:
    scenes = family_scenes("train", config.n_scenes, generators=config.generators, start=config.first_scene)
    nav = Navigator(scenes, NavigatorConfig(), seeds=[config.seed * 1000 + i for i in range(len(scenes))])
    rec = _Recorder(nav)
    eps = nav.run(progress=progress, on_step=rec)
    rng = np.random.default_rng(config.seed)
    samples = []
    m_o = scenes[0].robot.mass_center
    for b, (scene, ep) in enumerate(zip(scenes, eps)):
        if not ep["success"]:
            continue
        frames = rec.frames[b]
        for k in range(0, len(frames) - max(config.horizons) - 1, config.stride):
            T = int(rng.choice(config.horizons))
            f0, window = frames[k], frames[k + 1:k + 1 + T]
            ids = f0["ids"][: config.max_obstacles]
            circles = f0["circles"][: config.max_obstacles]
            # alpha_ref: each start obstacle's alpha averaged over the window (where it stayed in the physics)
            alpha_ref = []
            for i, cid in enumerate(ids):
                vals = [fr["alpha"][fr["ids"].index(cid)] for fr in [f0] + window[:-1] if cid in fr["ids"]]
                alpha_ref.append(float(np.mean(vals)) if vals else float(f0["alpha"][i]))
            st = f0["state"]
            tok = build_tokens(st["center"], st["p_center"] / m_o, float(st["scale"]),
                               float(np.sqrt(np.mean(st["psi"] ** 2))), f0["goal"], circles)
            samples.append({
                "scene": scene.name, "step": k, "T": T, "circles": circles, "goal": f0["goal"],
                "tokens": {"obstacles": tok.obstacles, "robot": tok.robot, "goal": tok.goal},
                "q0": st,
                "q_ref": {key: np.stack([fr["state"][key] for fr in window]) for key in ("center", "theta", "scale")},
                "v_ref": np.stack([fr["state"]["p_center"] / m_o for fr in window]),
                "coeff_ref": {name: float(np.mean([f0[name]] + [fr[name] for fr in window[:-1]]))
                              for name in ("beta", "lam", "mu", "port")} | {"alpha": np.array(alpha_ref)},
            })
    manifest = {"format": FORMAT, "version": __version__, "family": "train", "config": asdict(config),
                "scenes": [s.name for s in scenes], "successful_episodes": int(sum(e["success"] for e in eps)),
                "samples": len(samples)}
    return {"manifest": manifest, "samples": samples}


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
    torch.save(_to_torch(dataset["samples"]), tmp)
    os.replace(tmp, out / "samples.pt")
    tmp = out / "manifest.json.tmp"
    tmp.write_text(json.dumps(dataset["manifest"], indent=1) + "\n")
    os.replace(tmp, out / "manifest.json")
    return out


def load_or_build(out_dir, config: dict, progress: bool = False) -> dict:
    """The dataset saved in ``out_dir``, built (from ``DatasetConfig(**config)``) and saved first if absent."""
    if (Path(out_dir) / "manifest.json").exists():
        return load(out_dir)
    data = build(DatasetConfig(**config), progress=progress)
    save(data, out_dir)
    return data


def load(out_dir) -> dict:
    out = Path(out_dir)
    manifest = json.loads((out / "manifest.json").read_text())
    if manifest.get("format") != FORMAT:
        from grlsnam.errors import GrlsnamInputError

        raise GrlsnamInputError("dataset.format", manifest.get("format"), f"expected {FORMAT!r}")
    samples = _to_numpy(torch.load(out / "samples.pt", weights_only=True))
    return {"manifest": manifest, "samples": samples}
