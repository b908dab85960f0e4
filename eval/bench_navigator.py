"""Navigator benchmark: environment steps per second at several batch sizes, and the time split.

    python -m eval.bench_navigator [--batches 1 16 128] [--steps 150]
    grlsnam bench navigator ...

B episodes of ``test-id`` gates/clutter scenes advance in lockstep for ``steps`` steps
(episodes that finish early stay masked). env-steps/s = B * steps / wall time; a short warm-up
run comes first so that loading modules is nobody's cost. The split is the
navigator's own timing of sensing, stages, policies (frame + shape rollouts), physics and
adaptation.
"""

from __future__ import annotations

import argparse
import json
import os
import time
from pathlib import Path

from grlsnam.families import family_scenes
from grlsnam.navigator import Navigator, NavigatorConfig


def bench(batch: int, steps: int) -> dict:
    scenes = family_scenes("test-id", batch, generators=["gates", "clutter"])
    nav = Navigator(scenes, NavigatorConfig(t_max=steps, energy_log_every=10_000, ring_log_every=10_000))
    t0 = time.perf_counter()
    nav.run()
    wall = time.perf_counter() - t0
    split = {k: v / wall for k, v in nav.timing.items()}
    return {"batch": batch, "steps": steps, "wall_s": wall, "env_steps_per_s": batch * steps / wall,
            "time_fraction": split}


def run(batches=(1, 16, 128), steps: int = 150, out: str | None = "results/bench/navigator.json") -> list:
    bench(1, 20)  # warm-up: module loads and first calls would otherwise be charged to the first batch
    rows = []
    for b in batches:
        r = bench(b, steps)
        rows.append(r)
        frac = " ".join(f"{k} {v * 100:4.1f}%" for k, v in r["time_fraction"].items())
        print(f"B={b:4d}  {r['env_steps_per_s']:9.1f} env-steps/s   ({frac})", flush=True)
    if len(rows) > 1:
        print(f"B={rows[-1]['batch']} / B={rows[0]['batch']}: "
              f"{rows[-1]['env_steps_per_s'] / rows[0]['env_steps_per_s']:.1f}x env-steps/s")
    if out:
        path = Path(out)
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_name(path.name + ".tmp")
        tmp.write_text(json.dumps({"rows": rows}, indent=1) + "\n")
        os.replace(tmp, path)
    return rows


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--batches", type=int, nargs="+", default=[1, 16, 128])
    ap.add_argument("--steps", type=int, default=150)
    ap.add_argument("--out", default="results/bench/navigator.json")
    a = ap.parse_args(argv)
    run(a.batches, a.steps, a.out)


if __name__ == "__main__":
    main()
