"""The navigator's acceptance run: 20 ``test-id`` scenes from ``gates`` and ``clutter``, the
constant meta-policy with online adaptation, one batch.

    python -m eval.studies.navigator_check [--n 20] [--family test-id] [--out results/navigator_check.json]

Prints success rate, collisions, mean SPL against the straight line (successful and all runs),
mean mapping ratio and whether the ring shrank below s = 1 inside every gate narrower than its
rest diameter.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

from grlsnam import jsonio
from grlsnam.errors import GrlsnamInputError, check_output_file
from grlsnam.world.families import family_scenes
from grlsnam.navigation.navigator import navigate


def main(argv=None):
    from grlsnam.invocation import doc_summary
    ap = argparse.ArgumentParser(description=doc_summary(__doc__))
    ap.add_argument("--n", type=int, default=20, help="scenes, >= 1 (default: %(default)s)")
    ap.add_argument("--family", default="test-id", help="scene family (default: %(default)s)")
    ap.add_argument("--generators", nargs="+", default=["gates", "clutter"],
                    help="the family's generators to draw from (default: %(default)s)")
    ap.add_argument("--out", default="results/navigator_check.json", help="output JSON (default: %(default)s)")
    a = ap.parse_args(argv)
    try:
        if a.n < 1:
            raise GrlsnamInputError("--n", a.n, "must be >= 1")
        check_output_file("--out", a.out)
        scenes = family_scenes(a.family, a.n, generators=a.generators)
    except GrlsnamInputError as exc:
        print(f"eval.studies.navigator_check: error: {exc}", file=sys.stderr)
        return 2
    t0 = time.perf_counter()
    eps = navigate(scenes, progress=True)
    wall = time.perf_counter() - t0
    squeezed, narrow = 0, 0
    for s, e in zip(scenes, eps):
        c = np.array(e["log"]["center"])
        for g in s.meta.get("gates", []):
            if g["gap"] < 2 * s.robot.rest_radius:
                near = np.abs(c[:, 0] - g["x"]) < 0.1
                if near.any():
                    narrow += 1
                    squeezed += int(np.min(np.array(e["log"]["scale"])[near]) < 1.0)
    succ = [e for e in eps if e["success"]]
    summary = {
        "family": a.family, "generators": a.generators, "episodes": len(eps),
        "success_rate": float(np.mean([e["success"] for e in eps])),
        "collisions": int(sum(e["collisions"] for e in eps)),
        "terminations": {k: sum(e["termination"] == k for e in eps) for k in ("success", "collision", "timeout", "stuck", "numerical")},
        "mean_spl_straight_all": float(np.mean([e["spl_straight"] for e in eps])),
        "mean_spl_straight_successful": float(np.mean([e["spl_straight"] for e in succ])) if succ else 0.0,
        "mean_mapping_ratio": float(np.mean([e["mapping_ratio"] for e in eps])),
        "mean_min_clearance_successful": float(np.mean([e["min_clearance"] for e in succ])) if succ else None,
        "narrow_gates_crossed": narrow, "narrow_gates_with_scale_below_1": squeezed,
        "wall_s": wall,
    }
    print(json.dumps(summary, indent=1))
    path = Path(a.out)
    path.parent.mkdir(parents=True, exist_ok=True)
    jsonio.write(path, {"summary": summary, "episodes": [{k: v for k, v in e.items() if k not in ("log", "rings")}
                                                         for e in eps]})
    return 0


if __name__ == "__main__":
    sys.exit(main())
