"""Issue-6 evidence: Table 2 (short-rollout stage tasks) and Table 5 (loss-term ablation).

    python -m training.tables [--out results/training_tables] [--workers 2]

* Table 5: the four (w_fric, w_multi) in {0, 0.1} x {0, 0.5} variants of the default config
  (w_fric is eq. 48's w_mu term), each trained by ``training.train`` and evaluated by the harness
  on test-id + test-ood scenes: collisions, min clearance, barrier violations, SPL, smoothness
  (mean +- std over episodes).
* Table 2: every held-back validation sample (horizon 2-6, the stage waypoint as goal) rolled out
  with the weights the policy proposes: success % (no penetration along the rollout and closer to
  the goal at T than at 0), mean state error ||c_T - c_ref,T|| and mean goal distance ||c_T - x_g||,
  for the trained policy and for the constant one.
"""

from __future__ import annotations

import argparse
import copy
import json
import os
from concurrent.futures import ProcessPoolExecutor
from multiprocessing import get_context
from pathlib import Path

import numpy as np
import torch
import warp as wp

VARIANTS = [(0.0, 0.0), (0.0, 0.5), (0.1, 0.0), (0.1, 0.5)]


def _train_variant(args):
    cfg, out = args
    from training.train import train

    return train(cfg, out, progress=False)


def short_rollout_table(policy, samples, model) -> dict:
    """Table 2 row for a meta-policy over validation samples (grouped by horizon)."""
    from grlsnam import physics as ph
    from grlsnam.bridge import RolloutEngine, warp_rollout
    from grlsnam.meta_policy import Tokens
    from training.dataset import STATE_KEYS

    ok, err, gdist = [], [], []
    p = model.params
    for s in samples:
        circles = np.asarray(s["circles"]).reshape(-1, 3)
        world = ph.RingWorld.build(model, [circles])
        tok = Tokens(np.asarray(s["tokens"]["obstacles"]).reshape(-1, 5), s["tokens"]["robot"], s["tokens"]["goal"])
        prop = policy.propose(tok)
        T = int(s["T"])
        eng = RolloutEngine(model, world, s["goal"], T)
        t64 = lambda v: torch.as_tensor(np.asarray(v, dtype=np.float64)).reshape(1, *np.shape(v))
        init = {k: t64(s["q0"][k]) for k in STATE_KEYS}
        head = np.asarray(s["goal"]) - np.asarray(s["q0"]["center"])
        head = head / max(np.linalg.norm(head), 1e-9)
        alpha = np.ones(world.n_max) * 1.5
        alpha[: len(prop.alpha)] = prop.alpha[: world.n_max]
        ctrl = {"beta": t64([prop.beta])[0], "lam": t64([prop.lam])[0], "alpha": t64(alpha), "mu": t64([prop.mu])[0],
                "port": t64(prop.port * head)}
        with torch.no_grad():
            tr = warp_rollout(eng, init, ctrl)
        cT = tr["center"][-1, 0].numpy()
        d_soft = (-torch.log(tr["soft_sum"]) / p.soft_kappa).numpy()
        g0 = np.linalg.norm(np.asarray(s["q0"]["center"]) - s["goal"])
        gT = np.linalg.norm(cT - s["goal"])
        ok.append(bool(d_soft.min() > 0 and gT < g0))
        err.append(float(np.linalg.norm(cT - np.asarray(s["q_ref"]["center"])[-1])))
        gdist.append(float(gT))
    return {"success_pct": 100 * float(np.mean(ok)), "state_error": float(np.mean(err)),
            "goal_distance": float(np.mean(gdist)), "samples": len(samples)}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--config", default=str(Path(__file__).parent / "configs" / "default.json"))
    ap.add_argument("--out", default="results/training_tables")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--scenes", type=int, default=8, help="scenes per split for the Table 5 evaluation")
    a = ap.parse_args(argv)
    from eval.evaluate import run_eval
    from eval.suite import suite_from_dict
    from grlsnam import physics as ph
    from grlsnam.meta_policy import ConstantMetaPolicy
    from grlsnam.meta_policy_net import LearnedMetaPolicy, load_checkpoint
    from training import dataset as ds
    from training.train import load_config

    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    base = load_config(a.config)
    jobs = []
    for w_fric, w_multi in VARIANTS:
        cfg = copy.deepcopy(base)
        cfg["weights"]["mu"], cfg["weights"]["multi"] = w_fric, w_multi
        jobs.append((cfg, str(out / f"fric{w_fric}_multi{w_multi}")))
    # one shared dataset: build once, copy into each variant folder
    shared = out / "shared"
    ds.load_or_build(shared / "dataset", base["dataset"])
    ds.load_or_build(shared / "validation", base["validation"])
    for _, d in jobs:
        for sub in ("dataset", "validation"):
            dst = Path(d) / sub
            if not (dst / "manifest.json").exists():
                dst.mkdir(parents=True, exist_ok=True)
                for f in (shared / sub).iterdir():
                    (dst / f.name).write_bytes(f.read_bytes())
    with ProcessPoolExecutor(max_workers=a.workers, mp_context=get_context("spawn")) as pool:
        list(pool.map(_train_variant, jobs))
    methods = [{"name": f"w_fric={wf}, w_multi={wm}", "method": "grlsnam",
                "meta_policy": str(Path(d) / "meta_policy.pt")} for (wf, wm), (_, d) in zip(VARIANTS, jobs)]
    suite = suite_from_dict({"format": "grlsnam-suite/1", "name": "table5",
                             "splits": [{"name": "test-id", "family": "test-id", "n": a.scenes},
                                        {"name": "test-ood", "family": "test-ood", "n": a.scenes}],
                             "methods": methods}, base=None)
    run_eval(suite, out / "table5_eval", workers=a.workers, progress=False, command="python -m training.tables")
    recs = [json.loads(l) for l in (out / "table5_eval" / "episodes.jsonl").read_text().splitlines() if l.strip()]
    lines = ["# Table 5 — loss-term ablation (trained by training.train, evaluated by the harness)", "",
             "| variant | success | collisions | min clearance (m) | barrier violations | SPL | smoothness (rad/m) |",
             "|---|---|---|---|---|---|---|"]
    ms = lambda v: f"{np.mean(v):.3f} ± {np.std(v):.3f}" if len(v) else "—"
    for m in methods:
        rs = [r for r in recs if r["method"] == m["name"] and r.get("error") is None]
        succ = [r for r in rs if r["success"]]
        lines.append(f"| {m['name']} | {np.mean([r['success'] for r in rs]):.2f} | {ms([r['collisions'] for r in rs])} | "
                     f"{ms([r['min_clearance'] for r in succ])} | {ms([r.get('barrier_violations', 0) for r in rs])} | "
                     f"{ms([r['spl'] for r in rs])} | {ms([r['smoothness'] for r in succ])} |")
    model = ph.RingModel(ph.RingParams(), wp.float64)
    val = ds.load(shared / "validation")["samples"]
    lines += ["", "# Table 2 — short-rollout stage tasks (validation samples, horizon 2–6, waypoint goals)", "",
              "| policy | success (%) | mean state error (m) | mean goal distance (m) | samples |", "|---|---|---|---|---|"]
    rows = {"constant (E.2)": ConstantMetaPolicy()}
    for (wf, wm), (_, d) in zip(VARIANTS, jobs):
        net, _ = load_checkpoint(Path(d) / "meta_policy.pt")
        rows[f"trained, w_fric={wf}, w_multi={wm}"] = LearnedMetaPolicy(net)
    for name, pol in rows.items():
        t2 = short_rollout_table(pol, val, model)
        lines.append(f"| {name} | {t2['success_pct']:.1f} | {t2['state_error']:.4f} | {t2['goal_distance']:.3f} | {t2['samples']} |")
    tmp = out / "tables.md.tmp"
    tmp.write_text("\n".join(lines) + "\n")
    os.replace(tmp, out / "tables.md")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
