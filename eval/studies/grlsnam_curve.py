"""GRL-SNAM's own learning curve (paper I.2), beside the deep-RL baselines' ones: the meta-policy
trained by Algorithm 2 with snapshots every ``--every`` gradient steps, each snapshot (and the
untrained network at step 0) driving the navigator (online adaptation on) on the held-back
``train`` scenes the deep-RL runs evaluate on (5000-5011).

    python -m eval.studies.grlsnam_curve [--config training/configs/default.json] [--every 100] [--out results/grlsnam_curve]

Writes ``curve.csv`` and ``curve.json`` (success and SPL per snapshot, the normalised AUC and the
gradient steps to 50 % success, the data budget: navigator windows and the teacher's rollout steps,
all collected before the first gradient step) and ``curve.png``.
"""

from __future__ import annotations

import argparse
import csv
import sys
from pathlib import Path


EVAL_SCENES = {"family": "train", "start": 5000, "n": 12}   # the deep-RL runs' held-back scenes


def evaluate(policy, scenes, shortest) -> dict:
    """The navigator with ``policy`` on ``scenes`` (SPL against ``shortest``, their feasible lengths),
    with the 95 % intervals of the success rate (Wilson) and of the mean SPL (percentile bootstrap)."""
    from eval.intervals import bootstrap_mean, wilson
    from grlsnam.navigation.metrics import spl, success_summary
    from grlsnam.navigation.navigator import NavigatorConfig, navigate

    eps = navigate(scenes, NavigatorConfig(), policy, seeds=list(range(len(scenes))))
    row = success_summary(eps, shortest)
    row["success_interval"] = list(wilson(sum(bool(e["success"]) for e in eps), len(eps)))
    row["collision_interval"] = list(wilson(sum(e["termination"] == "collision" for e in eps), len(eps)))
    row["mean_spl_interval"] = list(bootstrap_mean([spl(e["success"], ref, e["path_length"])
                                                    for e, ref in zip(eps, shortest)]))
    return row


def run(config_path, every: int, out: Path, progress: bool = True, evaluate_only: bool = False) -> dict:
    """Train with snapshots and evaluate each; with ``evaluate_only``, evaluate the snapshots an
    earlier run left in ``out/train`` again (after a navigator change), keeping its training record."""
    from grlsnam import jsonio
    from grlsnam.world.families import family_scenes
    from grlsnam.world.any_angle import reference_length
    from grlsnam.navigation.meta_policy import ConstantMetaPolicy
    from grlsnam.learning.meta_policy_net import LearnedMetaPolicy, load_checkpoint
    from grlsnam.navigation.metrics import normalised_auc, steps_to_threshold
    from training.train import load_config, train

    if evaluate_only:   # the earlier run's own config and snapshot spacing, not the command line's
        import torch
        from grlsnam.errors import GrlsnamInputError

        need = [out / "curve.json", out / "train" / "checkpoint.pt", out / "train" / "dataset" / "samples.pt"]
        if not all(p.is_file() for p in need) or not list((out / "train" / "snapshots").glob("step-*.pt")):
            raise GrlsnamInputError("--evaluate-only", str(out), "needs an earlier run's curve.json, train/checkpoint.pt, "
                                    "train/dataset and train/snapshots")
        earlier = jsonio.read(out / "curve.json", "--evaluate-only")
        state = torch.load(out / "train" / "checkpoint.pt", weights_only=True)
        if not isinstance(earlier, dict) or not isinstance(state, dict) or "train_config" not in state:
            raise GrlsnamInputError("--evaluate-only", str(out), "curve.json or train/checkpoint.pt is not an earlier run's")
        cfg = state["train_config"]
        every = cfg.get("snapshot_every", every)
        trained_by = earlier.get("trained_by", earlier.get("command"))
        summary = {"wall_s": earlier.get("train_wall_s"), "dataset_wall_s": earlier.get("dataset_wall_s")}
    else:
        cfg = load_config(config_path)
        cfg["snapshot_every"] = every
        out.mkdir(parents=True, exist_ok=True)
        summary = train(cfg, out / "train", progress=progress)
    scenes = family_scenes(EVAL_SCENES["family"], EVAL_SCENES["n"], start=EVAL_SCENES["start"])
    shortest = [reference_length(sc) for sc in scenes]
    rows = []
    for step in sorted(int(p.stem.split("-")[1]) for p in (out / "train" / "snapshots").glob("step-*.pt")):
        net, _ = load_checkpoint(out / "train" / "snapshots" / f"step-{step}.pt")
        rows.append({"gradient_step": step, **evaluate(LearnedMetaPolicy(net), scenes, shortest)})
        if progress:
            print(f"  step {step}: success {rows[-1]['success_rate']:.2f}", flush=True)
    constant = evaluate(ConstantMetaPolicy(), scenes, shortest)
    with open(out / "curve.csv", "w", newline="") as fh:
        flat = [{k2: v2 for k, v in r.items()
                 for k2, v2 in (((f"{k}_low", v[0]), (f"{k}_high", v[1])) if isinstance(v, list) else ((k, v),))}
                for r in rows]   # an interval as two columns
        w = csv.DictWriter(fh, fieldnames=list(flat[0]))
        w.writeheader()
        w.writerows(flat)
    import torch

    samples = torch.load(out / "train" / "dataset" / "samples.pt", weights_only=True)["samples"]
    teacher = cfg["dataset"].get("teacher", {})
    from training.teacher import TeacherConfig

    iters = teacher.get("iterations", TeacherConfig().iterations)
    steps = [r["gradient_step"] for r in rows]
    succ = [r["success_rate"] for r in rows]
    command = f"python -m eval.studies.grlsnam_curve --config {config_path} --every {every} --out {out}"
    if evaluate_only:
        command = f"python -m eval.studies.grlsnam_curve --out {out} --evaluate-only"
    else:
        trained_by = command
    result = {"command": command, "trained_by": trained_by,
              "eval_scenes": EVAL_SCENES, "curve": rows, "constant_policy": constant,
              "normalised_auc": normalised_auc(steps, succ), "gradient_steps_to_50pct": steps_to_threshold(steps, succ, 0.5),
              "data": {"windows": len(samples), "teacher_iterations_per_window": iters,
                       "teacher_rollout_steps": int(sum(int(s["T"]) for s in samples) * iters),
                       "navigator_scenes": cfg["dataset"]["n_scenes"]},
              "train_wall_s": summary.get("wall_s"), "dataset_wall_s": summary.get("dataset_wall_s")}
    jsonio.write(out / "curve.json", result, indent=1)
    _plot(rows, constant, out / "curve.png")
    return result


def _plot(rows, constant, path: Path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(5.5, 3.2), dpi=110)
    ax.plot([r["gradient_step"] for r in rows], [r["success_rate"] for r in rows], "o-", label="learned meta-policy")
    ax.axhline(constant["success_rate"], ls="--", c="gray", label="constant (E.2)")
    ax.set_xlabel("gradient steps (Algorithm 2)")
    ax.set_ylabel("success, held-back train scenes")
    ax.set_ylim(-0.03, 1.03)
    ax.legend(loc="best")
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def main(argv=None) -> int:
    from grlsnam.errors import GrlsnamInputError, check_output_folder, is_int
    from training.configs import DEFAULT_CONFIG

    from grlsnam.invocation import doc_summary
    ap = argparse.ArgumentParser(description=doc_summary(__doc__))
    ap.add_argument("--config", default=str(DEFAULT_CONFIG), help="training config (default: the shipped one)")
    ap.add_argument("--every", type=int, default=100, help="gradient steps between snapshots, >= 1 (default: %(default)s)")
    ap.add_argument("--out", default="results/grlsnam_curve", help="output folder (default: %(default)s)")
    ap.add_argument("--quiet", action="store_true", help="no progress")
    ap.add_argument("--evaluate-only", action="store_true",
                    help="evaluate the snapshots of an earlier run in --out again, without training "
                         "(its own config and snapshot spacing; --config and --every are not used)")
    a = ap.parse_args(argv)
    try:
        if not is_int(a.every) or a.every < 1:
            raise GrlsnamInputError("--every", a.every, "must be an integer >= 1")
        res = run(a.config, a.every, check_output_folder("--out", a.out), progress=not a.quiet,
                  evaluate_only=a.evaluate_only)
    except GrlsnamInputError as exc:
        print(f"eval.studies.grlsnam_curve: error: {exc}", file=sys.stderr)
        return 2
    print(f"normalised AUC {res['normalised_auc']:.3f}, gradient steps to 50 %: {res['gradient_steps_to_50pct']}; "
          f"constant policy {res['constant_policy']['success_rate']:.2f}; wrote {a.out}/curve.json")
    return 0


if __name__ == "__main__":
    sys.exit(main())
