"""Where GRL-SNAM's paths lose length against the shortest feasible path, measured on train scenes.

    python -m eval.studies.path_efficiency [--n 32] [--first 5000] [--generators paper,paper-case2,paper-e1]
                                           [--bound-n 30] [--out results/path-efficiency.json]

Each generator's ``train`` scenes from index ``first`` (away from the training data, 0-1007, and
``navigator-train``, 3000-3039) are navigated three ways: the navigator as shipped; with the stage
planner's former 5 cm passage margin (``StageConfig(margin=0.05)``: passages narrower than
r_min + 5 cm were tried only when no wider one was left); and with the whole map sensed from the
start (a sensing window 8 m beyond the ring, so the stage plans see every obstacle). Per variant:
successes, collisions, and the detour (path length / the any-angle shortest feasible path,
``grlsnam.world.any_angle``) over successful runs with its 95 % bootstrap interval. The gap between
the first and the last is what seeing only a local window costs; what is left with the whole map is
the planner's preference for roomy passages.

First, geometry only (no navigation): on each generator's first ``bound-n`` ``test-id`` scenes
(the suites' scenes), the mean straight-line SPL of the shortest feasible path for a disc of our
r_min, of the authors' minimum radius (0.3 x 0.35 m) and of a point, against l and against
l - 0.30 m (the authors' SPL stops the path 0.30 m short of the goal): the second is the most a
robot of that size that keeps clear can score by the authors' SPL.
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import replace

import numpy as np

from grlsnam import jsonio
from grlsnam.errors import GrlsnamInputError, check_output_file

from ..intervals import bootstrap_mean, fmt_interval, rate_cell

FULL_MAP = 8.0   # m: a sensing-window margin that covers every generated world from anywhere in it
AUTHORS_R_MIN = 0.3 * 0.35   # m: their ring's minimum radius (s = 0.3 of r = 0.35)
PAPER_REACH = 0.30           # m: the authors' success radius, where their path length stops


def bounds(generator: str, n: int) -> dict:
    """Mean straight / shortest feasible path over the first ``n`` test-id scenes, per disc radius."""
    from grlsnam.world.any_angle import shortest_feasible_path
    from grlsnam.world.families import family_scenes

    scenes = family_scenes("test-id", n, [generator])
    out = {"generator": generator, "scenes": n}
    for name, radius in (("r_min", scenes[0].robot.r_min), ("authors_r_min", AUTHORS_R_MIN), ("point", 0.0)):
        v, w = [], []
        for s in scenes:
            p = shortest_feasible_path(s, radius)
            straight = float(np.linalg.norm(s.goal - s.start))
            v.append(0.0 if p is None else straight / p.length)
            # the authors' SPL stops the path PAPER_REACH short of the goal: at most straight / (l - reach)
            w.append(0.0 if p is None else min(1.0, straight / max(p.length - PAPER_REACH, 1e-9)))
        out[name] = {"radius": radius, "mean": float(np.mean(v)), "mean_interval": bootstrap_mean(v),
                     "at_least_0.95": int(np.sum(np.array(v) >= 0.95)),
                     "mean_with_reach": float(np.mean(w)), "mean_with_reach_interval": bootstrap_mean(w),
                     "at_least_0.95_with_reach": int(np.sum(np.array(w) >= 0.95))}
    return out


def variants() -> dict:
    """The three navigator configurations compared (name -> NavigatorConfig)."""
    from grlsnam.navigation.navigator import NavigatorConfig
    from grlsnam.navigation.policies import SensorConfig
    from grlsnam.navigation.stages import StageConfig

    return {"shipped": NavigatorConfig(),
            "stage margin 5 cm": NavigatorConfig(stage=replace(StageConfig(), margin=0.05)),
            "whole map sensed": NavigatorConfig(sensor=replace(SensorConfig(), h_min=FULL_MAP, h_max=FULL_MAP))}


def measure(generator: str, n: int, first: int, config) -> dict:
    from grlsnam.navigation.metrics import add_record_metrics
    from grlsnam.navigation.navigator import navigate
    from grlsnam.world.any_angle import reference_length
    from grlsnam.world.families import family_scenes

    scenes = family_scenes("train", n, [generator], start=first)
    eps = navigate(scenes, config, seeds=list(range(first, first + n)))
    for ep, scene in zip(eps, scenes):
        add_record_metrics(ep, scene, reference_length(scene))
    ok = [e for e in eps if e["success"]]
    detour = np.array([e["detour"] for e in ok])
    lo, hi = bootstrap_mean(detour) if len(detour) > 1 else (np.nan, np.nan)
    authors = [e["paper_spl"] for e in eps if e["paper_success"]]
    return {"generator": generator, "episodes": n, "successes": len(ok),
            "collisions": int(sum(e["termination"] == "collision" for e in eps)),
            "detour": float(detour.mean()) if len(detour) else None, "detour_interval": [float(lo), float(hi)],
            "detour_max": float(detour.max()) if len(detour) else None,
            "spl_straight_authors": float(np.mean(authors)) if authors else None,
            "spl_straight_authors_interval": bootstrap_mean(authors) if authors else None}


def main(argv=None) -> int:
    from grlsnam.invocation import doc_summary

    ap = argparse.ArgumentParser(prog="python -m eval.studies.path_efficiency", description=doc_summary(__doc__))
    ap.add_argument("--n", type=int, default=32, help="train scenes per generator (default 32)")
    ap.add_argument("--first", type=int, default=5000, help="train-family index of the first scene (default 5000)")
    ap.add_argument("--generators", default="paper,paper-case2,paper-e1", help="comma-separated generator names")
    ap.add_argument("--bound-n", type=int, default=30, help="test-id scenes per generator for the bounds (default 30)")
    ap.add_argument("--out", default="results/path-efficiency.json", help="the rows as JSON")
    args = ap.parse_args(argv)
    try:
        if args.n < 2:
            raise GrlsnamInputError("--n", args.n, "must be an integer >= 2")
        if args.bound_n < 1:
            raise GrlsnamInputError("--bound-n", args.bound_n, "must be an integer >= 1")
        if args.first < 0:
            raise GrlsnamInputError("--first", args.first, "must be an integer >= 0")
        from grlsnam.world.families import FAMILIES

        gens = [g.strip() for g in args.generators.split(",") if g.strip()]
        for g in gens:
            if g not in FAMILIES["train"]["configs"]:
                raise GrlsnamInputError("--generators", g, f"unknown generator; choose from {sorted(FAMILIES['train']['configs'])}")
        check_output_file("--out", args.out)
    except GrlsnamInputError as e:
        print(f"python -m eval.studies.path_efficiency: {e}", file=sys.stderr)
        return 2
    command = "python -m eval.studies.path_efficiency " + " ".join(argv if argv is not None else sys.argv[1:])
    geometry = [bounds(g, args.bound_n) for g in gens]
    print("| generator (test-id scenes) | bound | ring, r_min | the authors' r_min, 0.105 m | point |\n|---|---|---|---|---|")
    for b in geometry:
        for label, m, k in (("straight / l", "mean", "at_least_0.95"),
                            ("straight / (l - 0.30), the authors' stop", "mean_with_reach", "at_least_0.95_with_reach")):
            cell = lambda r: (f"{fmt_interval(b[r][m], b[r][m + '_interval'], 3)} "
                              f"({b[r][k]}/{b['scenes']} >= 0.95, {rate_cell(b[r][k], b['scenes'])})")
            print(f"| {b['generator']} ({b['scenes']}) | {label} | {cell('r_min')} | {cell('authors_r_min')} | {cell('point')} |")
    print()
    rows = []
    print("| generator | navigator | success | collisions | detour (successful runs) | max | straight-line SPL (authors') |")
    print("|---|---|---|---|---|---|---|")
    for g in gens:
        for name, cfg in variants().items():
            r = measure(g, args.n, args.first, cfg) | {"variant": name}
            rows.append(r)
            d = "—" if r["detour"] is None else f"{r['detour']:.3f} [{r['detour_interval'][0]:.3f}, {r['detour_interval'][1]:.3f}]"
            mx = "—" if r["detour_max"] is None else f"{r['detour_max']:.2f}"
            sp = fmt_interval(r["spl_straight_authors"], r["spl_straight_authors_interval"], 3)
            print(f"| {g} | {name} | {r['successes']}/{r['episodes']}, {rate_cell(r['successes'], r['episodes'], 3)} | "
                  f"{r['collisions']}, {rate_cell(r['collisions'], r['episodes'], 3)} | {d} | {mx} | {sp} |", flush=True)
            # written after every row: an interrupted study keeps what it measured
            jsonio.write(args.out, {"command": command, "bounds": geometry, "rows": rows})
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
