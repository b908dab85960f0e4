"""The task objective J of meta-policies on a dataset's held-out windows (issue 27's first measure).

    python -m training.held_out results/train/validation [--policy constant --policy best-constant
        --policy learned --policy PATH ...] [--kicks K] [--json OUT]

For every window of the dataset (built by ``grlsnam train``: ``OUT/validation`` holds train-family
scenes the training never drew a batch from), each policy's coefficients drive the same T-step Warp
rollout on the window's true world, and J is the teacher's objective (``training.teacher.objective``)
of that rollout; ``teacher`` is the offline solver's own coefficients for the window (its J is the
room a policy can reach). Printed per policy: mean J with a 95 % bootstrap interval, the windows
solved (x* reached, no penetration), and against the ``--reference`` policy (default
``best-constant``) the per-window difference with a paired Wilcoxon signed-rank test and the share
of the gap between the reference and the teacher that the policy closes. ``--kicks K`` scores each
noisy window as the mean over K rollouts under its level's velocity kicks (seeded), as the
training's task term does.
"""

from __future__ import annotations

import argparse
import json
import sys

import numpy as np
import torch
import warp as wp
from scipy.stats import wilcoxon

from grlsnam import jsonio
from grlsnam import physics as ph
from grlsnam.coefficients import E2_DEFAULTS
from grlsnam.errors import GrlsnamInputError
from grlsnam.intervals import bootstrap_mean, bootstrap_stat, rounded, wilson
from grlsnam.learning.choice import meta_policy_path
from grlsnam.learning.meta_policy_net import load_checkpoint

from . import dataset as ds
from .teacher import SCALAR_COEFFS, TeacherConfig, WindowBatch, constant_zeta, evaluate, objective
from .train import DTYPE, student_zeta

BATCH = 64


def teacher_zeta(samples: list, batch: WindowBatch) -> dict:
    """The teacher's solved coefficients of each window (alpha per true circle, E.2's beyond)."""
    z = {k: torch.as_tensor([float(s["coeff_ref"][k]) for s in samples], dtype=DTYPE) for k in SCALAR_COEFFS}
    alpha = torch.full((len(samples), batch.world.n_max), E2_DEFAULTS["alpha"], dtype=DTYPE)
    for b, s in enumerate(samples):
        a = np.asarray(s["coeff_ref"]["alpha"], dtype=np.float64)
        alpha[b, : len(a)] = torch.as_tensor(a)
    z["alpha"] = alpha
    return z


def policy_zeta(name: str, net, samples: list, batch: WindowBatch) -> dict:
    if name == "teacher":
        return teacher_zeta(samples, batch)
    if net is None:   # constant: E.2
        return constant_zeta(batch)
    with torch.no_grad():
        return student_zeta(net, samples, batch)[0]


def scores(data: dict, policies: list[str], kicks: int = 0, seed: int = 0) -> dict:
    """Per policy: J per window (nominal, and under ``kicks`` kick draws if > 0) and success."""
    samples, rasters = data["samples"], data["rasters"]
    if not samples:
        raise GrlsnamInputError("dataset", "samples", "no windows")
    tcfg = TeacherConfig(**data["manifest"]["config"].get("teacher", {}))
    model = ph.RingModel(ph.RingParams(), wp.float64)
    nets = {}
    for p in policies:
        if p == "teacher":
            nets[p] = None
            continue
        path = meta_policy_path(p, "--policy")
        nets[p] = None if path is None else load_checkpoint(path)[0].to(DTYPE).eval()
    out = {p: {"J": [], "success": [], "closest_distance": [], "min_clearance": [], "J_kicked": []} for p in policies}
    by_T = {}
    for i, s in enumerate(samples):   # one rollout horizon per batch
        by_T.setdefault(int(s["T"]), []).append(i)
    chunks = [(T, ids[k:k + BATCH]) for T, ids in sorted(by_T.items()) for k in range(0, len(ids), BATCH)]
    for T, idx in chunks:
        part = [samples[i] for i in idx]
        batch = WindowBatch(model, part, rasters, T)
        kicked = WindowBatch(model, part, rasters, T, kicks, seed, first=idx[0]) if kicks > 0 else None
        for p in policies:
            zeta = policy_zeta(p, nets[p], part, batch)
            ev = evaluate(model, batch, zeta, tcfg)
            out[p]["J"].append(ev["J"])
            for k in ("success", "closest_distance", "min_clearance"):
                out[p][k].append(ev[k])
            if kicked is not None:
                with torch.no_grad():
                    out[p]["J_kicked"].append(objective(model, kicked, zeta, kicked.rollout(zeta), tcfg)["J"].numpy())
    return {p: {k: np.concatenate(v) if v else None for k, v in r.items()} for p, r in out.items()}


def gap_closed(ref, teacher, policy) -> float:
    """The share of the gap between the reference's and the teacher's mean J that the policy's mean
    J closes (nan where the teacher is not below the reference)."""
    room = float(np.mean(ref) - np.mean(teacher))
    return (float(np.mean(ref) - np.mean(policy)) / room) if room > 0 else float("nan")


def report(res: dict, reference: str | None) -> dict:
    """Means with their 95 % intervals (percentile bootstrap over windows; Wilson for the windows
    solved and for the share of windows better than ``reference``), and against ``reference`` (and
    the teacher, if scored) the share of the gap closed with its paired BCa bootstrap interval
    (``grlsnam.intervals``; every interval from its own fixed seed, so adding one moves no other)."""
    rep = {}
    for p, r in res.items():
        n = int(len(r["J"]))
        row = {"windows": n, "J": round(float(r["J"].mean()), 4), "J_95ci": rounded(bootstrap_mean(r["J"])),
               "solved": round(float(r["success"].mean()), 4),
               "solved_95ci": rounded(wilson(int(r["success"].sum()), n))}
        for k in ("closest_distance", "min_clearance"):
            if r.get(k) is not None:
                row[k] = round(float(r[k].mean()), 4)
                row[f"{k}_95ci"] = rounded(bootstrap_mean(r[k]))
        if r["J_kicked"] is not None:
            row["J_under_kicks"] = round(float(r["J_kicked"].mean()), 4)
            row["J_under_kicks_95ci"] = rounded(bootstrap_mean(r["J_kicked"]))
        rep[p] = row
    if reference in res:
        ref = res[reference]["J"]
        for p, r in res.items():
            if p in (reference, "teacher"):
                continue
            d = r["J"] - ref
            row = rep[p]
            row[f"vs_{reference}"] = {"mean_difference": round(float(d.mean()), 4),
                                      "median_difference": round(float(np.median(d)), 4),
                                      "difference_95ci": rounded(bootstrap_mean(d)),
                                      "better_windows": int((d < 0).sum()), "worse_windows": int((d > 0).sum()),
                                      "better_share": round(float((d < 0).mean()), 4),
                                      "better_share_95ci": rounded(wilson(int((d < 0).sum()), len(d))),
                                      "wilcoxon_p": float(wilcoxon(d).pvalue) if np.any(d != 0) else 1.0}
            if "teacher" in res:
                # the same windows resampled for all three (paired rows: reference, teacher, policy)
                rows = np.stack([ref, res["teacher"]["J"], r["J"]], axis=1)
                value = gap_closed(*rows.T)
                row[f"gap_closed_vs_{reference}"] = round(value, 3) if np.isfinite(value) else None
                row[f"gap_closed_vs_{reference}_95ci"] = \
                    rounded(bootstrap_stat(rows, lambda x: gap_closed(*x.T)), 3) if np.isfinite(value) else None
    return rep


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m training.held_out", description=__doc__.split("\n\n")[0])
    ap.add_argument("folder", help="a dataset folder, e.g. results/train/validation")
    ap.add_argument("--policy", action="append",
                    help="constant, learned, best-constant, teacher or a checkpoint path (repeatable; default: "
                         "constant, best-constant, learned, teacher)")
    ap.add_argument("--reference", default="best-constant", help="the policy the gap is measured from (default: %(default)s)")
    ap.add_argument("--kicks", type=int, default=0, help="also score noisy windows under K velocity-kick draws")
    ap.add_argument("--json", help="also write the report here")
    a = ap.parse_args(argv)
    policies = a.policy or ["constant", "best-constant", "learned", "teacher"]
    try:
        if a.kicks < 0:
            raise GrlsnamInputError("--kicks", a.kicks, "must be >= 0")
        rep = report(scores(ds.load(a.folder), policies, a.kicks), a.reference)
    except GrlsnamInputError as exc:
        print(f"python -m training.held_out: error: {exc}", file=sys.stderr)
        return 2
    print(json.dumps(rep, indent=1))
    if a.json:
        jsonio.write(a.json, rep, indent=1)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
