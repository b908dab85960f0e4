"""Tables 2 and 5 of the paper for the meta-policy (docs/training.md).

    python -m eval.studies.tables [--tables 2 5] [--out results/training_tables] [--workers 2]

* Table 5: the four (w_fric, w_multi) in {0, 0.1} x {0, 0.5} variants of the default config
  (w_fric is eq. 48's w_mu term), each trained by ``training.train`` and evaluated by the harness
  on test-id + test-ood scenes: success, collisions, min clearance, barrier violations, SPL, smoothness
  (each with its 95 % interval: Wilson for the rate, percentile bootstrap for the means).
* Table 2: stage-level tasks, one per stage entry on held-out ``train`` scenes and dungeon test
  maps: the coefficients a policy proposes at the entry, held for the whole window, drive the Warp
  rollout (true map) towards the stage exit; success %, mean state error against the teacher's
  rollout, final distance to the exit, for the constant policy, the best constant, the learned one,
  the deep-RL coeff policies and the teacher.
"""

from __future__ import annotations

import argparse
import copy
import os
import sys
from concurrent.futures import ProcessPoolExecutor, as_completed
from multiprocessing import get_context
from pathlib import Path

import numpy as np
import warp as wp
from tqdm import tqdm

from grlsnam.distributed import pool_worker_init  # pool workers exit with their parent: no orphan trains on

VARIANTS = [(0.0, 0.0), (0.0, 0.5), (0.1, 0.0), (0.1, 0.5)]


def _train_variant(args):
    cfg, out = args
    from training.train import train

    return train(cfg, out, progress=False)


TABLE2_TEACHER = {"horizon": 150, "iterations": 30, "reach_tolerance": 0.25}
TABLE2_SCENES = {"family": "train", "first_scene": 3000, "n_scenes": 9}     # held out from training (0-31, 1000-1007)
TABLE2_DUNGEONS = ("test/1.png", "test/2.png")                               # shipped maps of the test split


def proposal_zeta(policy, windows, batch) -> dict:
    """A meta-policy's proposal on each window's tokens, as the coefficients of the teacher's world
    (a true circle gets the alpha of the token it was sensed as, E.2's where it was not sensed)."""
    from training.dataset import circle_token_pairs, sample_tokens
    from training.teacher import SCALAR_COEFFS, constant_zeta

    z = constant_zeta(batch)
    for b, w in enumerate(windows):
        prop = policy.propose(sample_tokens(w))
        for k in SCALAR_COEFFS:
            z[k][b] = float(getattr(prop, k))
        for j, circle in circle_token_pairs(w, len(prop.alpha)):
            z["alpha"][b, circle] = float(prop.alpha[j])
    return z


def stage_windows(progress: bool = False, n_scenes: int | None = None, dungeons=TABLE2_DUNGEONS):
    """Table 2's tasks: one window per stage entry (target: the stage exit) on held-out ``train``
    scenes (all three noise levels) and on dungeon test maps (no noise)."""
    from grlsnam.world.dungeon import SHIPPED_MAPS, load_dungeon
    from grlsnam.world.families import family_scenes
    from training.dataset import DatasetConfig, collect_windows

    cfg = DatasetConfig(**{k: v for k, v in TABLE2_SCENES.items() if k != "n_scenes"},
                        n_scenes=n_scenes or TABLE2_SCENES["n_scenes"], teacher=TABLE2_TEACHER, seed=3)
    scenes = family_scenes(cfg.family, cfg.n_scenes, start=cfg.first_scene)
    wins, scenes, rasters = collect_windows(cfg, progress, scenes=scenes, stage=True)
    groups = [("train (held out)", wins, rasters)]
    dmaps = [load_dungeon(SHIPPED_MAPS / d) for d in dungeons]
    if dmaps:
        dcfg = DatasetConfig(n_scenes=len(dmaps), noise_levels=(0.0,), teacher=TABLE2_TEACHER, seed=3)
        dw, _, dr = collect_windows(dcfg, progress, scenes=dmaps, stage=True, t_max=900)
        groups.append(("dungeon (test maps)", dw, dr))
    return groups


def stage_table(policies: dict, windows, rasters, model, progress: bool = False) -> dict:
    """Per policy (and the teacher): success (the exit reached within the tolerance with no
    penetration), mean state error against the teacher's rollout, mean final distance to the exit, the
    means with their percentile-bootstrap intervals over the windows."""
    from eval.intervals import bootstrap_mean
    from training.teacher import TeacherConfig, WindowBatch, evaluate, solve_batch

    tcfg = TeacherConfig(**TABLE2_TEACHER)
    rows = {name: {"success": [], "state_error": [], "goal_distance": []} for name in [*policies, "teacher"]}
    for s in tqdm(range(0, len(windows), tcfg.batch), desc="Table 2: teacher and policies", unit="batch",
                  disable=not progress):
        wins = windows[s:s + tcfg.batch]
        wb = WindowBatch(model, wins, rasters, tcfg.horizon)
        ref = evaluate(model, wb, solve_batch(model, wb, tcfg)["zeta"], tcfg)
        c_ref = ref["trajectory"]["center"].numpy()
        for name in rows:
            ev = ref if name == "teacher" else evaluate(model, wb, proposal_zeta(policies[name], wins, wb), tcfg)
            c = ev["trajectory"]["center"].numpy()
            rows[name]["success"].append(ev["success"])
            rows[name]["state_error"].append(np.linalg.norm(c - c_ref, axis=2).mean(axis=0))
            rows[name]["goal_distance"].append(ev["final_distance"])
    out = {}
    for name, r in rows.items():
        succ, err, dist = (np.concatenate(r[k]) for k in ("success", "state_error", "goal_distance"))
        out[name] = {"success_pct": 100 * float(np.mean(succ)), "successes": int(np.sum(succ)),
                     "state_error": float(np.mean(err)), "state_error_interval": bootstrap_mean(err),
                     "goal_distance": float(np.mean(dist)), "goal_distance_interval": bootstrap_mean(dist),
                     "windows": len(windows)}
    return out


def table2_lines(policies: dict, progress: bool = False, n_scenes: int | None = None) -> list:
    from eval.intervals import fmt_interval, rate_cell
    from grlsnam import physics as ph

    model = ph.RingModel(ph.RingParams(), wp.float64)
    t = TABLE2_TEACHER
    lines = ["# Table 2 — stage-level tasks (stage entry to its exit)", "",
             f"One window per stage entry on held-out `train` scenes (indices {TABLE2_SCENES['first_scene']}+, "
             f"sensing noise 0 / 0.05 / 0.10) and on dungeon test maps; coefficients fixed over "
             f"{t['horizon']} steps ({t['horizon'] * 0.03:.1f} s), the stage exit as goal, the true map in the physics. "
             f"Success: the centre comes within {t['reach_tolerance']} m of the exit, no penetration. State error: mean "
             f"||c_t - c_t(teacher)||.", "",
             "95 % intervals: Wilson for the success rate, percentile bootstrap over the windows for the means.", "",
             "| windows | policy | success (%) | mean state error (m) | mean final distance to exit (m) | windows |",
             "|---|---|---|---|---|---|"]
    for group, wins, rasters in stage_windows(progress, n_scenes):
        if not wins:
            continue
        for name, r in stage_table(policies, wins, rasters, model, progress).items():
            lines.append(f"| {group} | {name} | {rate_cell(r['successes'], r['windows'], 1, percent=True)} | "
                         f"{fmt_interval(r['state_error'], r['state_error_interval'], 3)} | "
                         f"{fmt_interval(r['goal_distance'], r['goal_distance_interval'], 3)} | {r['windows']} |")
    return lines


def table5_lines(base: dict, out: Path, workers: int, n_scenes: int) -> list:
    from eval.evaluate import run_eval
    from eval.runner import read_done
    from eval.suite import suite_from_dict
    from training import dataset as ds

    jobs = []
    for w_fric, w_multi in VARIANTS:
        cfg = copy.deepcopy(base)
        cfg["weights"]["mu"], cfg["weights"]["multi"] = w_fric, w_multi
        jobs.append((cfg, str(out / f"fric{w_fric}_multi{w_multi}")))
    # one shared dataset: build once, copy into each variant folder
    shared = out / "shared"
    for sub in ("dataset", "validation"):
        print(f"tables: Table 5: building the shared {sub} in {shared / sub}", file=sys.stderr, flush=True)
        ds.load_or_build(shared / sub, ds.dataset_config(base[sub], sub), progress=True)
    for _, d in jobs:
        for sub in ("dataset", "validation"):
            dst = Path(d) / sub
            dst.mkdir(parents=True, exist_ok=True)
            for f in (shared / sub).iterdir():
                (dst / f.name).write_bytes(f.read_bytes())
    with ProcessPoolExecutor(max_workers=workers, mp_context=get_context("spawn"), initializer=pool_worker_init,
                             initargs=(os.getpid(),)) as pool:
        futures = [pool.submit(_train_variant, j) for j in jobs]
        for f in tqdm(as_completed(futures), total=len(futures), desc="Table 5: train variants", unit="variant"):
            f.result()
    methods = [{"name": f"w_fric={wf}, w_multi={wm}", "method": "grlsnam",
                "meta_policy": str(Path(d).resolve() / "meta_policy.pt")} for (wf, wm), (_, d) in zip(VARIANTS, jobs)]
    suite = suite_from_dict({"format": "grlsnam-suite/1", "name": "table5",
                             "splits": [{"name": "test-id", "family": "test-id", "n": n_scenes},
                                        {"name": "test-ood", "family": "test-ood", "n": n_scenes}],
                             "methods": methods}, base=None)
    run_eval(suite, out / "table5_eval", workers=workers, progress=True, command="python -m eval.studies.tables")
    recs = list(read_done(out / "table5_eval" / "episodes.jsonl").values())
    return table5_table(recs, [m["name"] for m in methods])


def table5_table(recs: list[dict], names: list[str]) -> list:
    """Table 5's rows from the harness's episode records: each cell with its 95 % interval as the
    reports give it (``eval.intervals.measure``: Wilson for a rate or a 0/1 column, the percentile
    bootstrap for a mean; min clearance and smoothness over the successful runs)."""
    from eval.intervals import fmt_interval, mean_cell, measure

    lines = ["# Table 5 — loss-term ablation (trained by training.train, evaluated by the harness)", "",
             "95 % intervals: Wilson for the success and collision rates, percentile bootstrap for the means "
             "(min clearance and smoothness over the successful runs).", "",
             "| variant | success | collisions | min clearance (m) | barrier violations | SPL (all episodes) | smoothness (rad/m) | episodes |",
             "|---|---|---|---|---|---|---|---|"]

    def cell(name, column, digits):
        return fmt_interval(*measure(recs, "all", name, None, column), digits)

    for name in names:
        rs = [r for r in recs if r["method"] == name and r.get("error") is None]
        lines.append(f"| {name} | {cell(name, 'success_rate', 2)} | {cell(name, 'collisions', 3)} | "
                     f"{cell(name, 'min_clearance', 3)} | {mean_cell([r.get('barrier_violations', 0) for r in rs], 3)} | "
                     f"{cell(name, 'spl_all', 3)} | {cell(name, 'smoothness', 3)} | {len(rs)} |")
    return lines


def main(argv=None):
    from grlsnam.invocation import doc_summary
    ap = argparse.ArgumentParser(description=doc_summary(__doc__))
    from training.configs import DEFAULT_CONFIG

    ap.add_argument("--config", default=str(DEFAULT_CONFIG),
                    help="training config of the Table 5 variants")
    ap.add_argument("--out", default="results/training_tables")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--scenes", type=int, default=8, help="scenes per split for the Table 5 evaluation")
    ap.add_argument("--tables", nargs="+", choices=["2", "5"], default=["2", "5"], help="which tables to make")
    ap.add_argument("--meta-policy", default=None,
                    help="checkpoint of the learned row of Table 2 (default: the shipped one)")
    ap.add_argument("--rl", nargs="*", default=None,
                    help="deep-RL coeff policies as Table 2 rows (METHOD or METHOD=POLICY.zip; default: the shipped "
                         "ppo-coeff, trpo-coeff and sac-coeff; none with a bare --rl)")
    a = ap.parse_args(argv)
    from grlsnam.errors import GrlsnamInputError

    try:
        return _make_tables(a)
    except GrlsnamInputError as exc:
        print(f"eval.studies.tables: error: {exc}", file=sys.stderr)
        return 2


def rl_policies(specs) -> dict:
    """Table 2's deep-RL rows: the coeff policies (a kin or dyn policy drives another body than the
    ring, so it has no coefficients to hold over a window)."""
    from grlsnam.baselines.deep_rl import ALGOS, RLCoeffMetaPolicy

    if specs is None:
        specs = [f"{a}-coeff" for a in ALGOS]
    out = {}
    for spec in specs:
        name, _, path = spec.partition("=")
        out[name] = RLCoeffMetaPolicy(name, path or None)
    return out


def _make_tables(a) -> int:
    from grlsnam.errors import GrlsnamInputError, check_output_folder
    from grlsnam.navigation.meta_policy import ConstantMetaPolicy
    from grlsnam.learning.meta_policy_net import (LearnedMetaPolicy, best_constant_checkpoint, default_checkpoint,
                                                  load_checkpoint)
    from training.train import load_config

    for field, v in (("--workers", a.workers), ("--scenes", a.scenes)):
        if v < 1:
            raise GrlsnamInputError(field, v, "must be >= 1")
    out = check_output_folder("--out", a.out)
    base = load_config(a.config)  # every input is checked before the long work (and before mkdir)
    net, _ = load_checkpoint(a.meta_policy or default_checkpoint())
    best, _ = load_checkpoint(best_constant_checkpoint())
    rl = rl_policies(a.rl)
    out.mkdir(parents=True, exist_ok=True)
    lines = []
    if "5" in a.tables:
        lines += table5_lines(base, out, a.workers, a.scenes) + [""]
    if "2" in a.tables:
        lines += table2_lines({"constant (E.2)": ConstantMetaPolicy(), "best constant": LearnedMetaPolicy(best),
                               "learned": LearnedMetaPolicy(net), **rl}, progress=True)
    tmp = out / "tables.md.tmp"
    tmp.write_text("\n".join(lines) + "\n")
    os.replace(tmp, out / "tables.md")
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main())
