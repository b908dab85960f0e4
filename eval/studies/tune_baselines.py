"""Parameter sweep of the local baselines (potential field, CBF, DWA) on held-out ``train`` scenes
only (never ``test-*``): every combination of a small grid per method, run by the evaluation
runner (parallel, resumable), ranked by success rate and then SPL over all episodes.

    python -m eval.studies.tune_baselines [--out results/tune_baselines] [--scenes 16] [--workers 2] [--resume]

Writes ``sweep.md`` (every combination's success and SPL) and ``chosen.json`` (the best per
method); docs/baselines.md records the chosen values, which are the controllers' defaults. The
``-point`` variants use the same parameters.
"""

from __future__ import annotations

import argparse
import itertools
import json
import sys

GRIDS = {
    "potential-field": {"k_att": [1.0, 1.5, 3.0], "k_rep": [0.005, 0.02, 0.08], "d0": [0.3, 0.6]},
    "cbf": {"k_nom": [1.0, 1.5, 3.0], "gamma": [1.0, 2.0, 5.0], "margin": [0.02, 0.05]},
    "dwa": {"w_heading": [0.5, 1.0, 2.0], "w_speed": [0.1, 0.3, 0.6], "horizon": [1.2, 2.0]},
}
FIRST_SCENE = 4000  # train indices 4000+: held out from training (0-31, 1000-1007) and its checks (2000+, 3000+)


def sweep_suite(n_scenes: int) -> dict:
    methods = []
    for method, grid in GRIDS.items():
        for values in itertools.product(*grid.values()):
            params = dict(zip(grid, values))
            name = method + "[" + ",".join(f"{k}={v}" for k, v in params.items()) + "]"
            methods.append({"name": name, "method": method, "params": params})
    return {"format": "grlsnam-suite/1", "name": "tune-baselines",
            "description": "baseline parameter sweep on held-out train scenes of every generator",
            "splits": [{"name": "train", "family": "train", "first": FIRST_SCENE, "n": n_scenes,
                        "generators": ["gates", "clutter", "sine-corridor", "paper"]}],
            "methods": methods, "trials": 1}


def rank(rows: list[dict]) -> dict:
    """The best combination per method: highest success rate, then highest SPL over all episodes."""
    best = {}
    for method in GRIDS:
        mine = [r for r in rows if r["method"].startswith(method + "[") and r["split"] == "train"]
        mine.sort(key=lambda r: (-(r["success_rate"] or 0.0), -(r["spl_all"] or 0.0), r["method"]))
        best[method] = mine
    return best


def main(argv=None) -> int:
    from eval.evaluate import run_eval
    from eval.intervals import fmt_interval, measure
    from eval.runner import read_done
    from eval.suite import suite_from_dict
    from grlsnam import jsonio
    from grlsnam.errors import GrlsnamInputError, check_output_folder

    from grlsnam.invocation import doc_summary
    ap = argparse.ArgumentParser(description=doc_summary(__doc__))
    ap.add_argument("--out", default="results/tune_baselines", help="output folder (default: %(default)s)")
    ap.add_argument("--scenes", type=int, default=16, help="held-out train scenes, >= 1 (default: %(default)s)")
    ap.add_argument("--workers", type=int, default=2, help="worker processes (default: %(default)s)")
    ap.add_argument("--resume", action="store_true", help="reuse the episodes already in OUT/episodes.jsonl")
    a = ap.parse_args(argv)
    try:
        for field, v in (("--scenes", a.scenes), ("--workers", a.workers)):
            if v < 1:
                raise GrlsnamInputError(field, v, "must be >= 1")
        out = check_output_folder("--out", a.out)
        suite = suite_from_dict(sweep_suite(a.scenes), base=None)
    except GrlsnamInputError as exc:
        print(f"tune_baselines: error: {exc}", file=sys.stderr)
        return 2
    rows = run_eval(suite, out, workers=a.workers, resume=a.resume, command="python -m eval.studies.tune_baselines",
                    figures_too=False)
    best = rank(rows)
    lines = ["# Baseline parameter sweep (held-out `train` scenes, indices "
             f"{FIRST_SCENE}–{FIRST_SCENE + a.scenes - 1}, every generator)", "",
             "Command: `python -m eval.studies.tune_baselines`. Ranked by success rate, then SPL over all episodes.", ""]
    lines += ["Each with its 95 % interval (Wilson for the success rate, percentile bootstrap for the means) "
              f"over the {a.scenes} episodes of a combination.", ""]
    records = list(read_done(out / "episodes.jsonl").values())

    def cell(name, column):
        value, interval = measure(records, "train", name, None, column)
        return fmt_interval(value, interval, 3)

    chosen = {}
    for method, ranked in best.items():
        lines += [f"## {method}", "", "| parameters | success | SPL (all episodes) | collisions / episode |", "|---|---|---|---|"]
        for r in ranked:
            lines.append(f"| {r['method'][len(method):]} | {cell(r['method'], 'success_rate')} | "
                         f"{cell(r['method'], 'spl_all')} | {cell(r['method'], 'collisions')} |")
        lines.append("")
        top = next(m for m in suite.methods if m["name"] == ranked[0]["method"])
        chosen[method] = {"params": top["params"], "success_rate": ranked[0]["success_rate"], "spl_all": ranked[0]["spl_all"]}
    jsonio.write(out / "chosen.json", chosen)
    (out / "sweep.md").write_text("\n".join(lines) + "\n")
    print(json.dumps(chosen, indent=1))
    print(f"wrote {out / 'sweep.md'} and {out / 'chosen.json'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
