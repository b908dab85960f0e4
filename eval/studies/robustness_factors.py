"""Which part of a robustness level costs what: the level's GRL-SNAM jobs of a suite rerun with each
factor alone (sensing noise, its four parts, velocity kicks, damping) and with the map's noise rules
(``MapUncertainty``) switched one by one. Tune on ``robustness-train`` (held-out ``train`` scenes),
never on ``test-*``.

    python -m eval.studies.robustness_factors [--suite robustness-train] [--level severe] [--method grlsnam]
                                      [--only VARIANT ...] [--navigator JSON] [--out results/robustness-factors]

``--navigator '{"T_y": 2, "adaptation": {"v_min": 0.15}}'`` reruns the variants with other navigator
settings (a what-if on train scenes; the shipped defaults are what the suites use).

Each variant is one lockstep navigator batch over the level's jobs (the same scenes, start
jitters and seeds as the suite; batched runs equal single runs). Writes ``factors.md`` (a table of
terminations per variant) and ``factors.json``; prints the table.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections import Counter
from dataclasses import replace

from grlsnam import jsonio
from grlsnam.errors import GrlsnamInputError, check_output_folder

TERMINATIONS = ("success", "collision", "stuck", "timeout", "numerical")   # the table's columns, in this order


def variants(sigma: float, kick: float, damping: float) -> list[dict]:
    """(name, sensing noise parts, velocity kick, damping, mapping rules) of each rerun."""
    from grlsnam.navigation.sensing import MapUncertainty, SensingNoise

    full = SensingNoise.from_level(sigma)
    default, off = MapUncertainty(), MapUncertainty.off()
    rows = [("the level", full, kick, damping, default),
            ("the level, map at face value", full, kick, damping, off),
            ("sensing noise only", full, 0.0, 1.0, default),
            ("kicks only", SensingNoise(), kick, 1.0, default),
            ("damping only", SensingNoise(), 0.0, damping, default),
            ("kicks + damping", SensingNoise(), kick, damping, default)]
    for part in ("position_sigma", "radius_error", "miss_probability", "false_positive_rate"):
        rows.append((f"only {part}", replace(SensingNoise(), **{part: getattr(full, part)}), 0.0, 1.0, default))
    rows += [("sensing only, map at face value", full, 0.0, 1.0, off),
             ("sensing only, retraction alone", full, 0.0, 1.0, replace(off, retract_after=default.retract_after)),
             ("sensing only, body rule alone", full, 0.0, 1.0, replace(off, free_margin=default.free_margin)),
             ("sensing only, + inflation kappa=1", full, 0.0, 1.0, replace(default, inflation=1.0))]
    return [dict(name=n, noise=s, kick=k, damping=d, mapping=m) for n, s, k, d, m in rows]


def level_jobs(suite, level: str, method: str) -> tuple[list[dict], dict]:
    from eval.suite import jobs

    picked = [j for j in jobs(suite) if j["method"]["name"] == method and level in j["perturbation"]["name"]]
    if not picked:
        raise GrlsnamInputError("--level", level, f"no {method} jobs of suite {suite.name} at such a level")
    perts = {j["perturbation"]["name"] for j in picked}
    if len(perts) > 1:
        raise GrlsnamInputError("--level", level, f"matches several levels: {sorted(perts)}")
    if picked[0]["method"]["method"] != "grlsnam":
        raise GrlsnamInputError("--method", method, "must be a GRL-SNAM method of the suite")
    return picked, picked[0]["perturbation"]


def navigator_overrides(text: str | None) -> dict:
    """``--navigator`` JSON: NavigatorConfig fields, ``adaptation`` a dict of AdaptationConfig fields,
    ``stage`` one of StageConfig fields."""
    from dataclasses import fields

    from grlsnam.navigation.adaptation import AdaptationConfig
    from grlsnam.navigation.navigator import NavigatorConfig
    from grlsnam.navigation.stages import StageConfig

    if not text:
        return {}
    try:
        d = json.loads(text)
    except json.JSONDecodeError as exc:
        raise GrlsnamInputError("--navigator", text, f"not JSON ({exc.msg})") from None
    if not isinstance(d, dict):
        raise GrlsnamInputError("--navigator", text, "must be a JSON object")
    names = {f.name for f in fields(NavigatorConfig)} - {"noise", "velocity_noise", "mapping"}
    bad = sorted(set(d) - names)
    if bad:
        raise GrlsnamInputError(f"--navigator.{bad[0]}", d[bad[0]], "not a navigator setting the variants may change")
    for key, cls in (("adaptation", AdaptationConfig), ("stage", StageConfig)):
        if key in d:
            a = d[key]
            if not isinstance(a, dict) or set(a) - {f.name for f in fields(cls)}:
                raise GrlsnamInputError(f"--navigator.{key}", a, f"must be an object of {cls.__name__} fields")
            d[key] = cls(**{k: tuple(v) if isinstance(v, list) else v for k, v in a.items()})
    NavigatorConfig(**d)   # a bad value is bad input now, not an error in the first variant
    return d


def run_variant(picked: list[dict], v: dict, overrides: dict | None = None) -> Counter:
    from eval.runner import _meta_policy, _prepare
    from grlsnam.methods.navigator import navigator_config
    from grlsnam.navigation.navigator import navigate

    scenes = []
    for j in picked:   # the job's jittered start, the variant's damping
        scenes.append(_prepare({**j, "perturbation": {"noise": 0.0, "dynamics": v["damping"]}})[0])
    cfg = navigator_config(picked[0]["method"]["navigator"], noise=v["noise"], velocity_noise=v["kick"],
                           mapping=v["mapping"], **(overrides or {}))
    eps = navigate(scenes, cfg, _meta_policy(picked[0]), seeds=[j["seed"] for j in picked])
    return Counter(e["termination"] for e in eps)


def table(rows: list[dict], n: int) -> str:
    lines = ["| variant | " + " | ".join(TERMINATIONS) + " |", "|---|" + "---|" * len(TERMINATIONS)]
    for r in rows:
        lines.append(f"| {r['name']} | " + " | ".join(f"{r['counts'].get(t, 0)}/{n}" if t == "success" else
                                                     str(r["counts"].get(t, 0)) for t in TERMINATIONS) + " |")
    return "\n".join(lines)


def main(argv=None) -> int:
    from grlsnam.invocation import doc_summary
    ap = argparse.ArgumentParser(description=doc_summary(__doc__))
    ap.add_argument("--suite", default="robustness-train")
    ap.add_argument("--level", default="severe", help="a substring of the level's name")
    ap.add_argument("--method", default="grlsnam", help="the suite's method name (a GRL-SNAM entry)")
    ap.add_argument("--only", nargs="+", metavar="VARIANT", help="run only these variants (exact names)")
    ap.add_argument("--navigator", help="JSON of navigator settings for every variant (a what-if)")
    ap.add_argument("--out", default="results/robustness-factors")
    args = ap.parse_args(argv)
    try:
        from eval.suite import load_suite

        picked, pert = level_jobs(load_suite(args.suite), args.level, args.method)
        sigma, dyn = float(pert.get("noise", 0.0)), float(pert.get("dynamics", 1.0))
        todo = variants(sigma, sigma, dyn)
        if args.only:
            names = [v["name"] for v in todo]
            for name in args.only:
                if name not in names:
                    raise GrlsnamInputError("--only", name, f"unknown variant; choose from {names}")
            todo = [v for v in todo if v["name"] in args.only]
        overrides = navigator_overrides(args.navigator)
        out = check_output_folder("--out", args.out)   # before the runs, not after them
    except (GrlsnamInputError, TypeError, ValueError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    from tqdm import tqdm

    rows = []
    for v in tqdm(todo, desc="variants", unit="batch"):
        t0 = time.perf_counter()
        rows.append({"name": v["name"], "counts": dict(run_variant(picked, v, overrides)),
                     "wall_s": time.perf_counter() - t0})
    out.mkdir(parents=True, exist_ok=True)
    cmd = f"python -m eval.studies.robustness_factors --suite {args.suite} --level {args.level} --method {args.method}"
    if args.only:
        cmd += " --only " + " ".join(f"'{n}'" for n in args.only)
    if args.navigator:
        cmd += f" --navigator '{args.navigator}'"
    head = f"{args.method} on {args.suite}, level {pert['name']}: {len(picked)} jobs per variant (`{cmd}`)"
    md = head + "\n\n" + table(rows, len(picked)) + "\n"
    (out / "factors.md").write_text(md)
    jsonio.write(out / "factors.json", {"command": cmd, "suite": args.suite, "level": pert, "method": args.method,
                                        "jobs": len(picked), "variants": rows}, indent=1)
    print(md)
    return 0


if __name__ == "__main__":
    sys.exit(main())
