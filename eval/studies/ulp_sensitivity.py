"""How much one episode's outcome tells: each GRL-SNAM job of a suite run as the suite runs it and
again with its start moved by one unit in the last place of the physics' scalar type (the
navigator's ring state is float32: about 2.4e-7 m at 2 m, 4.8e-7 m at 4 m), all else equal
(scene, seeds, noise draws, navigator settings). The navigator is deterministic, so any difference
is the dynamics amplifying a rounding-size change (barrier contacts, the secant adaptation,
re-plans): where an episode's termination flips under such a change, a one-episode difference
between two methods or two builds is within numerical noise.

    python -m eval.studies.ulp_sensitivity [--suite learned] [--method grlsnam-learned ...] [--out results/ulp-sensitivity]

Writes ``ulp.json`` (per job: both terminations, steps and minimum clearances) and ``ulp.md``
(per method and perturbation: episodes, terminations that flip, how the success count moves,
and the median change of steps and minimum clearance where both runs succeed); prints the table.
"""

from __future__ import annotations

import argparse
import sys
import time
from collections import defaultdict

import numpy as np

from grlsnam import jsonio
from grlsnam.errors import GrlsnamInputError, check_output_folder


PHYSICS_DTYPE = np.float32   # the navigator's RingModel scalar type (a test holds the two together)


def nudged(scene, dtype=PHYSICS_DTYPE):
    """The scene with its start moved by one ulp of ``dtype`` in x and y: the start as the physics
    stores it, and the next value up (everything else the same objects)."""
    import dataclasses

    start = scene.start.astype(dtype)
    return dataclasses.replace(scene, start=np.nextafter(start, dtype(np.inf)).astype(np.float64), meta=dict(scene.meta))


def groups(jobs: list[dict]) -> dict:
    """GRL-SNAM jobs by (method, perturbation, prepared robot): the batches the suite's runner
    forms (``eval.runner.run_batch``), each job with its prepared scene and noise
    (``_prepare``, done once per job)."""
    from eval.runner import _prepare

    out = defaultdict(list)
    for j in jobs:
        scene, noise = _prepare(j)
        out[(j["method"]["name"], j["perturbation"]["name"], repr(scene.robot))].append((j, scene, noise))
    return out


def run_group(group: list, nudge: bool) -> list[dict]:
    """One lockstep navigator batch over a group of :func:`groups`, as the suite's runner runs it
    (``eval.runner.run_prepared``), optionally with every start nudged."""
    from eval.runner import run_prepared

    jobs = [j for j, _, _ in group]
    scenes = [nudged(s) if nudge else s for _, s, _ in group]
    return run_prepared(jobs, scenes, group[0][2])


def compare(rows: list[dict]) -> dict:
    """Flips and changes over the (as run, nudged) pairs of one method and perturbation."""
    flips = [r for r in rows if r["termination"][0] != r["termination"][1]]
    both = [r for r in rows if r["termination"] == ["success", "success"]]
    steps = [abs(r["steps"][1] - r["steps"][0]) for r in both]
    clear = [abs(r["min_clearance"][1] - r["min_clearance"][0]) for r in both]
    return {"episodes": len(rows), "flips": len(flips),
            "success": [sum(r["termination"][i] == "success" for r in rows) for i in (0, 1)],
            "flipped": [f"{r['key']}: {r['termination'][0]} -> {r['termination'][1]}" for r in flips],
            "median_abs_steps_change": float(np.median(steps)) if steps else None,
            "median_abs_min_clearance_change_m": float(np.median(clear)) if clear else None,
            "changed_episodes": sum(r["steps"][0] != r["steps"][1] or r["min_clearance"][0] != r["min_clearance"][1]
                                    for r in rows)}


def table(summary: dict) -> str:
    lines = ["| method | perturbation | episodes | changed at all | terminations flip | successes (as run -> nudged) "
             "| median change of steps (both succeed) | of min clearance (m) |", "|---|---|---|---|---|---|---|---|"]
    for (method, pert), s in summary.items():
        fmt = (lambda v, f: "-" if v is None else format(v, f))
        lines.append(f"| {method} | {pert} | {s['episodes']} | {s['changed_episodes']} | {s['flips']} "
                     f"| {s['success'][0]} -> {s['success'][1]} | {fmt(s['median_abs_steps_change'], '.0f')} "
                     f"| {fmt(s['median_abs_min_clearance_change_m'], '.4f')} |")
    return "\n".join(lines)


def main(argv=None) -> int:
    from grlsnam.invocation import doc_summary
    ap = argparse.ArgumentParser(description=doc_summary(__doc__))
    ap.add_argument("--suite", default="learned", help="a suite name or JSON file (its GRL-SNAM jobs are run)")
    ap.add_argument("--method", nargs="+", metavar="NAME", help="only these GRL-SNAM methods of the suite")
    ap.add_argument("--out", default="results/ulp-sensitivity", help="output folder (default: results/ulp-sensitivity)")
    args = ap.parse_args(argv)
    try:
        from eval.suite import jobs as suite_jobs
        from eval.suite import load_suite

        suite = load_suite(args.suite)
        todo = [j for j in suite_jobs(suite) if j["method"]["method"] == "grlsnam"]
        names = sorted({j["method"]["name"] for j in todo})
        if not todo:
            raise GrlsnamInputError("--suite", args.suite, "has no GRL-SNAM methods")
        for name in args.method or ():
            if name not in names:
                raise GrlsnamInputError("--method", name, f"not a GRL-SNAM method of the suite; choose from {names}")
        if args.method:
            todo = [j for j in todo if j["method"]["name"] in args.method]
        out = check_output_folder("--out", args.out)
    except (GrlsnamInputError, TypeError, ValueError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    from tqdm import tqdm

    t0 = time.perf_counter()
    rows, by = [], defaultdict(list)
    batches = groups(todo)
    for (method, pert, _), group in tqdm(batches.items(), desc="batches (as run + nudged)", unit="batch"):
        pair = run_group(group, nudge=False), run_group(group, nudge=True)
        for (j, _, _), a, b in zip(group, *pair):
            row = {"key": j["key"], "method": method, "perturbation": pert,
                   "termination": [a["termination"], b["termination"]], "steps": [a["steps"], b["steps"]],
                   "min_clearance": [a["min_clearance"], b["min_clearance"]]}
            rows.append(row)
            by[(method, pert)].append(row)
    summary = {k: compare(v) for k, v in by.items()}
    out.mkdir(parents=True, exist_ok=True)
    cmd = f"python -m eval.studies.ulp_sensitivity --suite {args.suite}" + (" --method " + " ".join(args.method) if args.method else "")
    md = (f"GRL-SNAM episodes of suite {suite.name}, each run as is and with its start moved by one float32 ulp "
          f"(`{cmd}`, {time.perf_counter() - t0:.0f} s)\n\n" + table(summary) + "\n")
    flipped = [f for s in summary.values() for f in s["flipped"]]
    if flipped:
        md += "\nFlipped: " + "; ".join(flipped) + "\n"
    (out / "ulp.md").write_text(md)
    jsonio.write(out / "ulp.json", {"command": cmd, "suite": suite.name,
                                    "summary": [{"method": m, "perturbation": p, **s} for (m, p), s in summary.items()],
                                    "episodes": rows}, indent=1)
    print(md)
    return 0


if __name__ == "__main__":
    sys.exit(main())
