"""``grlsnam eval``: run a suite and write ``results/<name>/`` (episodes.jsonl, summary.csv,
report.md, figures)."""

from __future__ import annotations

import json
import sys
from pathlib import Path

from grlsnam.distributed import check_backend
from grlsnam.errors import GrlsnamInputError, check_output_folder
from grlsnam.invocation import invocation, resume_command

from . import figures
from .report import write_tables
from .runner import EvalInterrupted, load_scene_ref, run_jobs
from .suite import Suite, _method_entry, jobs, load_checked, load_suite


def build_suite(suite: str | None, scenes=None, methods=None, trials=None, meta_policy: str | None = None) -> Suite:
    """The suite to run: a suite file, or ``scenes`` (JSON files) with ``methods``; ``meta_policy``
    (constant, learned or a checkpoint) for every method entry that takes one, only where the
    entries are built here (``--scenes`` or ``--methods``: a suite file names its own)."""
    from grlsnam.methods import get

    for m in methods or []:
        get(m, "--methods")
    if methods and len(set(methods)) != len(methods):
        raise GrlsnamInputError("--methods", ",".join(methods), "names a method twice")
    if scenes and suite:
        raise GrlsnamInputError("--suite", suite, "give --suite or --scenes, not both")
    if trials is not None and trials < 1:
        raise GrlsnamInputError("--trials", trials, "must be >= 1")
    if scenes:
        from grlsnam.world.scene import load_scene

        for i, p in enumerate(scenes):
            if not Path(p).is_file():
                raise GrlsnamInputError(f"--scenes[{i}]", p, "not a scene file")
            load_checked(load_scene, p, f"--scenes[{i}]")  # a bad scene is bad input (exit 2), not an episode error
        s = Suite("custom", [{"name": "custom", "scenes": [str(Path(p).resolve()) for p in scenes]}],
                  [_method_entry(m, i) for i, m in enumerate(methods or ["grlsnam"])], trials or 1)
        return with_meta_policy(s, meta_policy)
    s = load_suite(suite or "default")
    if methods:
        s.methods = [_method_entry(m, i) for i, m in enumerate(methods)]
    elif meta_policy is not None:
        raise GrlsnamInputError("--meta-policy", meta_policy, "goes with --scenes or --methods (a suite file names "
                                "each method entry's own meta_policy)")
    if trials is not None:  # >= 1, checked above
        s.trials = trials
    return with_meta_policy(s, meta_policy)


def with_meta_policy(s: Suite, meta_policy: str | None) -> Suite:
    """``s`` with ``meta_policy`` set on every method entry whose method takes one."""
    if meta_policy is None:
        return s
    from grlsnam.learning.choice import meta_policy_path
    from grlsnam.methods import get

    path = meta_policy_path(meta_policy, "--meta-policy")
    takers = [m for m in s.methods if get(m["method"]).takes_meta_policy]
    if not takers:
        raise GrlsnamInputError("--meta-policy", meta_policy, f"no method of {[m['name'] for m in s.methods]} takes one")
    for m in takers:
        m["meta_policy"] = None if path is None else str(path)
    return s


def run_eval(suite: Suite, out_dir, workers: int = 2, resume: bool = False, progress: bool = True,
             command: str = "grlsnam eval", figures_too: bool = True, backend: str = "pool",
             address: str | None = None) -> list[dict]:
    out = Path(out_dir)
    js = jobs(suite)
    if out.is_dir():
        # the report and summary are made from the records at the end: until then none of an earlier
        # run's stands beside records it did not come from (an interrupted run leaves episodes only)
        for name in ("report.md", "report.html", "summary.csv"):
            (out / name).unlink(missing_ok=True)
        if not resume:  # a fresh run's figures are its own: none of an earlier run stays
            for f in out.glob("fig*.png"):
                f.unlink()
    records = run_jobs(js, out, workers=workers, resume=resume, progress=progress, backend=backend, address=address)
    rows = write_tables(records, out, suite.name, command, suite.reference, suite.paper_tables)
    ok = [r for r in records if r.get("error") is None]
    if ok and figures_too:
        figures.fig9(ok, out)
        split = next((s["name"] for s in suite.splits if "ood" in s["name"]), suite.splits[0]["name"])
        job0 = next(j for j in js if j["split"] == split)
        scene = load_scene_ref(job0["scene_ref"])
        figures.fig8(ok, scene, split, 0, out)
        figures.fig10(out / "traces", out)
        figures.fig4(scene, out)
    from .html_report import write_html

    try:   # report.html: the tables, the figures and each trial-0 episode's replay, one page
        write_html(out)
    except Exception as exc:  # noqa: BLE001 - the episodes and report.md stand; the page is an extra
        print(f"grlsnam: warning: report.html not written ({type(exc).__name__}: {exc})", file=sys.stderr)
    return rows


def main_eval(args) -> int:
    if args.methods is not None and not args.methods.strip():
        raise GrlsnamInputError("--methods", args.methods, "must name at least one method")
    methods = args.methods.split(",") if args.methods else None
    suite = build_suite(args.suite, args.scenes, methods, args.trials, getattr(args, "meta_policy", None))
    out = args.out or f"results/{suite.name}"
    if args.workers < 1:
        raise GrlsnamInputError("--workers", args.workers, "must be >= 1")
    check_output_folder("--out", out)
    check_backend(args.backend, args.address)   # Ray not installed: one line and exit 2, before any work
    command = invocation(args)
    try:
        rows = run_eval(suite, out, workers=args.workers, resume=args.resume, progress=not args.json, command=command,
                        backend=args.backend, address=args.address)
    except EvalInterrupted as stop:
        print(f"grlsnam: interrupted: {stop.done} of {stop.total} episodes are in {stop.path}; "
              f"continue with: {resume_command(command)}",
              file=sys.stderr)
        return 130
    if args.json:
        print(json.dumps(rows, indent=1))
    else:
        print(success_table(rows))
        multi = len({x["split"] for x in rows}) > 1
        errors = sum(r["errors"] for r in rows if r["split"] == "all" or not multi)
        if errors:
            print(f"{errors} episodes ended in an error: see the report's Errors section")
        print(f"report: {Path(out) / 'report.md'} and {Path(out) / 'report.html'} (tables: summary.csv, figures: "
              "fig*.png; one episode: grlsnam show)")
    return 0


def success_table(rows: list[dict]) -> str:
    """Success rate per method and split (nominal level), as printed at the end of ``grlsnam eval``."""
    splits = list(dict.fromkeys(r["split"] for r in rows))
    methods = list(dict.fromkeys(r["method"] for r in rows))
    cell = {(r["method"], r["split"]): r for r in rows if r["perturbation"] == rows[0]["perturbation"]}
    w = max([len("success rate")] + [len(m) for m in methods])
    lines = [f"{'success rate':<{w}}  " + "  ".join(f"{s:>10}" for s in splits)]
    for m in methods:
        vals = []
        for s in splits:
            r = cell.get((m, s))
            vals.append(f"{str(r['successes']) + '/' + str(r['episodes']):>10}" if r else " " * 10)
        lines.append(f"{m:<{w}}  " + "  ".join(vals))
    return "\n".join(lines)
