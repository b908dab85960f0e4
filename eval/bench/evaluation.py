"""Evaluation throughput: episodes per minute per method on default-suite scenes, one worker
and two (``grlsnam bench eval``); with ``backends=("pool", "ray")`` the same jobs also as Ray tasks
on a local instance of two CPUs (its start-up counted: that is its overhead on one machine)."""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

from grlsnam import jsonio
from grlsnam.errors import GrlsnamInputError, is_int

from ..runner import run_jobs
from ..suite import jobs, load_suite


def run(n_scenes: int = 4, out: str = "results/bench/eval.json", backends=("pool",)) -> dict:
    suite = load_suite("default")
    k = len(suite.splits)
    if not is_int(n_scenes) or n_scenes < k or n_scenes % k:
        raise GrlsnamInputError("--scenes", n_scenes, f"must be a positive multiple of {k} (an equal share per split "
                                                     f"of the default suite)")
    for sp in suite.splits:
        sp["n"] = n_scenes // k
    all_jobs = jobs(suite)
    res = {"per_method": {}, "workers": {}}
    with tempfile.TemporaryDirectory() as d:
        recs = run_jobs(all_jobs, Path(d) / "w1", workers=1, progress=False)
        for m in dict.fromkeys(r["method"] for r in recs):
            t = sum(r.get("wall_s", 0.0) for r in recs if r["method"] == m)
            k = sum(r["method"] == m for r in recs)
            res["per_method"][m] = {"episodes": k, "episodes_per_min_one_worker": 60 * k / max(t, 1e-9)}
        def timed(folder: str, **kw) -> dict:
            t0 = time.perf_counter()
            run_jobs(all_jobs, Path(d) / folder, progress=False, **kw)
            wall = time.perf_counter() - t0
            return {"episodes": len(all_jobs), "wall_s": wall, "episodes_per_min": 60 * len(all_jobs) / wall}

        for w in (1, 2):
            res["workers"][w] = timed(f"run{w}", workers=w)
        if "ray" in backends:
            res["ray"] = dict(timed("ray", workers=2, backend="ray"), cpus=2)
    for m, v in res["per_method"].items():
        print(f"{m:16s} {v['episodes_per_min_one_worker']:8.1f} episodes/min (one worker, in-process time)")
    for w, v in res["workers"].items():
        print(f"workers={w}: {v['episodes']} episodes in {v['wall_s']:.1f} s = {v['episodes_per_min']:.1f} episodes/min")
    if "ray" in res:
        v = res["ray"]
        print(f"ray (local, 2 CPUs, start-up included): {v['episodes']} episodes in {v['wall_s']:.1f} s = "
              f"{v['episodes_per_min']:.1f} episodes/min")
    p = Path(out)
    p.parent.mkdir(parents=True, exist_ok=True)
    jsonio.write(p, res, indent=1)
    return res
