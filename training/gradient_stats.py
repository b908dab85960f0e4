"""How usable the Warp-rollout gradient of the task objective is (issue 27; Suh et al., 2022): per
window, dJ/dz for the five context-free coefficients z (unconstrained, as the network's heads and
the best-constant reference see them), by horizon and under velocity-kick draws.

    python -m training.gradient_stats results/train/validation [--checkpoint best-constant]
        [--horizons 20 40 80] [--draws 4] [--windows 128]   (N windows spread evenly over the dataset)

Printed per horizon: the norm of the mean gradient over the windows (the signal a batch sees), the
mean per-window norm, their ratio (1: every window agrees; near 0: they cancel), the share of
windows whose gradient is not finite, and, over ``draws`` seeded kick draws on the noisy windows,
the median over windows of the draws' standard deviation relative to their mean norm (the
variance the disturbance alone adds); each with its 95 % interval over the windows (the BCa
bootstrap, ``grlsnam.intervals.bootstrap_stat``; Wilson for the share). The point z is the
checkpoint's constant (E.2, placed as the network's initial outputs are, with ``--checkpoint constant``). As in training, z's alpha goes to the
true circles the window's tokens were sensed from and E.2's alpha to the others.
"""

from __future__ import annotations

import argparse
import json
import sys

import numpy as np
import torch
import warp as wp

from grlsnam import physics as ph
from grlsnam.coefficients import E2_DEFAULTS, from_unconstrained, to_unconstrained
from grlsnam.errors import GrlsnamInputError
from grlsnam.intervals import bootstrap_stat, rounded, wilson
from grlsnam.learning.choice import meta_policy_path
from grlsnam.learning.meta_policy_net import CONSTANT_ORDER, INIT_MARGIN, load_checkpoint

from . import dataset as ds
from .teacher import TeacherConfig, WindowBatch, objective
from .train import DTYPE, circle_alpha


def constant_point(name: str) -> torch.Tensor:
    """The five unconstrained numbers of a constant checkpoint (E.2's for ``constant``)."""
    path = meta_policy_path(name, "--checkpoint")
    if path is None:
        return torch.as_tensor([float(to_unconstrained(k, E2_DEFAULTS[k], INIT_MARGIN)) for k in CONSTANT_ORDER],
                               dtype=DTYPE)
    net, _ = load_checkpoint(path)
    if not net.config.constant:
        raise GrlsnamInputError("--checkpoint", name, "is not a constant (network.constant) checkpoint")
    return net.constant_logits.detach().to(DTYPE)


def window_gradients(model, samples, rasters, z: torch.Tensor, horizon: int, tcfg: TeacherConfig,
                     kicks: int = 0, seed: int = 0, tokens: int = 16) -> np.ndarray:
    """(B, 5) dJ_b/dz per window (windows are independent rollouts: one backward of the sum); z's
    alpha on the true circles the first ``tokens`` tokens were sensed from, E.2's on the rest."""
    batch = WindowBatch(model, samples, rasters, horizon, kicks, seed)
    B, n = len(samples), batch.world.n_max
    L = z.detach().repeat(B, 1).requires_grad_(True)
    zeta = {k: from_unconstrained(k, L[:, i]) for i, k in enumerate(CONSTANT_ORDER) if k != "alpha"}
    a = from_unconstrained("alpha", L[:, CONSTANT_ORDER.index("alpha")])[:, None].expand(B, tokens)
    zeta["alpha"] = circle_alpha(samples, a, n, tokens)   # as the student's: E.2's on unsensed circles
    J = objective(model, batch, zeta, batch.rollout(zeta), tcfg)["J"]
    J.sum().backward()
    return L.grad.numpy().copy()


def _agreement(g: np.ndarray) -> float:
    """||mean over windows|| / mean per-window norm of the rows of g."""
    return float(np.linalg.norm(g.mean(axis=0)) / np.linalg.norm(g, axis=1).mean())


def statistics(data: dict, z: torch.Tensor, horizons, draws: int, n_windows: int) -> dict:
    every = data["samples"]
    pick = np.unique(np.linspace(0, len(every) - 1, min(n_windows, len(every))).round().astype(int)) if every else []
    samples = [every[i] for i in pick]   # spread over the dataset's scenes, so every noise level is in
    if not samples:
        raise GrlsnamInputError("dataset", "samples", "no windows")
    rasters = data["rasters"]
    tcfg = TeacherConfig(**data["manifest"]["config"].get("teacher", {}))
    model = ph.RingModel(ph.RingParams(), wp.float64)
    noisy = [s for s in samples if float(s["noise"]) > 0]
    out = {}
    for T in horizons:
        g = window_gradients(model, samples, rasters, z, T, tcfg)
        ok = np.isfinite(g).all(axis=1)
        mean_norm = float(np.linalg.norm(g[ok].mean(axis=0))) if ok.any() else float("nan")
        per = float(np.linalg.norm(g[ok], axis=1).mean()) if ok.any() else float("nan")
        row = {"windows": len(samples), "non_finite_share": round(float(1 - ok.mean()), 4),
               "non_finite_share_95ci": rounded(wilson(int((~ok).sum()), len(ok))),
               "mean_gradient_norm": round(mean_norm, 5), "per_window_norm": round(per, 5),
               "agreement": round(mean_norm / per, 4) if per > 0 else None,
               "agreement_95ci": rounded(bootstrap_stat(g[ok], _agreement))}
        if noisy and draws > 1:
            G = np.stack([window_gradients(model, noisy, rasters, z, T, tcfg, 1, seed=d) for d in range(draws)])
            fine = np.isfinite(G).all(axis=(0, 2))
            spread = np.linalg.norm(G[:, fine].std(axis=0), axis=1) / np.maximum(
                np.linalg.norm(G[:, fine].mean(axis=0), axis=1), 1e-12)
            row |= {"noisy_windows": len(noisy), "kick_draws": draws,
                    "kick_relative_std_median": round(float(np.median(spread)), 3) if fine.any() else None,
                    "kick_relative_std_median_95ci": rounded(bootstrap_stat(spread, np.median)),
                    "kick_non_finite_share": round(float(1 - fine.mean()), 4)}
        out[f"T={T}"] = row
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m training.gradient_stats", description=__doc__.split("\n\n")[0])
    ap.add_argument("folder", help="a dataset folder, e.g. results/train/validation")
    ap.add_argument("--checkpoint", default="best-constant", help="a constant checkpoint, best-constant or constant (E.2)")
    ap.add_argument("--horizons", type=int, nargs="+", default=[20, 40, 80])
    ap.add_argument("--draws", type=int, default=4, help="kick draws per noisy window")
    ap.add_argument("--windows", type=int, default=128, help="N windows spread evenly over the dataset")
    a = ap.parse_args(argv)
    try:
        for name, v, low in (("--draws", a.draws, 0), ("--windows", a.windows, 1), ("--horizons", min(a.horizons), 1)):
            if v < low:
                raise GrlsnamInputError(name, v, f"must be >= {low}")
        rep = statistics(ds.load(a.folder), constant_point(a.checkpoint), a.horizons, a.draws, a.windows)
    except GrlsnamInputError as exc:
        print(f"python -m training.gradient_stats: error: {exc}", file=sys.stderr)
        return 2
    print(json.dumps(rep, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
