"""Navigator benchmark: environment steps per second at several batch sizes, and the time split.

    python -m eval.bench.navigator [--batches 1 16 128] [--steps 300] [--repeats 3]
    grlsnam bench navigator ...

B episodes of ``test-id`` gates/clutter scenes advance in lockstep for ``steps`` steps
(episodes that finish early stay masked). env-steps/s = B * steps / wall time. Each batch size
runs ``repeats`` times, the batch sizes taking turns (1, 16, 128, 1, 16, 128, ...), and the best
run of each counts: this machine's speed drifts by up to 2x within minutes, and taking turns
lets every batch size see the same conditions (as ``bench kernels`` does). A short warm-up run
comes first so that loading modules is nobody's cost. The split is the navigator's own timing:
sensing and stages (the events, in Python), policies (the port input, the shape rollout's fresh
start clearance after sensing, the frame rollout with ``--frame-rollout``), physics (the step
with the shape policy's step on its contact pass, the clearances and the observables),
adaptation and bookkeeping (termination, log, ring outlines); ``plans_per_step`` counts the
stage managers' shortest-path plans (stage starts and re-plans) per env-step. The wall time is
``Navigator.run`` whole: the episode records it builds at the end count too.
"""

from __future__ import annotations

import argparse
import os
import time
from pathlib import Path

from grlsnam import jsonio
from grlsnam.world.families import family_scenes
from grlsnam.navigation.navigator import Navigator, NavigatorConfig


def bench(batch: int, steps: int, scenes=None, frame_rollout: bool = False) -> dict:
    scenes = scenes if scenes is not None else family_scenes("test-id", batch, generators=["gates", "clutter"])
    nav = Navigator(scenes, NavigatorConfig(t_max=steps, energy_log_every=10_000, ring_log_every=10_000,
                                            frame_rollout=frame_rollout))
    t0 = time.perf_counter()
    nav.run()
    wall = time.perf_counter() - t0
    split = {k: v / wall for k, v in nav.timing.items()}
    plans = sum(len(sm.history) + sm.replans for sm in nav.stages)
    return {"batch": batch, "steps": steps, "wall_s": wall, "env_steps_per_s": batch * steps / wall,
            "time_fraction": split, "plans_per_step": plans / (batch * steps)}


def step_cost(small: dict, large: dict) -> dict | None:
    """The time per step as a fixed part F plus m per robot, from two batch sizes: the speed-up
    at B is then B (F + m) / (F + B m), at most (F + m) / m however large B grows."""
    b1, b2 = small["batch"], large["batch"]
    if b2 <= b1:
        return None
    t1, t2 = b1 / small["env_steps_per_s"], b2 / large["env_steps_per_s"]
    m = (t2 - t1) / (b2 - b1)
    return {"fixed_s": t1 - b1 * m, "per_robot_s": m, "from_batches": [b1, b2]}


def run(batches=(1, 16, 128), steps: int = 300, out: str | None = "results/bench/navigator.json",
        repeats: int = 3, frame_rollout: bool = False) -> list:
    bench(1, 20)  # warm-up: module loads and first calls would otherwise be charged to the first batch
    scenes = {b: family_scenes("test-id", b, generators=["gates", "clutter"]) for b in batches}
    best, runs = {}, {b: [] for b in batches}
    for r in range(repeats):
        for b in batches:
            res = bench(b, steps, scenes[b], frame_rollout)
            runs[b].append(res["env_steps_per_s"])
            if b not in best or res["env_steps_per_s"] > best[b]["env_steps_per_s"]:
                best[b] = res
            print(f"  run {r + 1}/{repeats}  B={b:4d}  {res['env_steps_per_s']:9.1f} env-steps/s", flush=True)
    rows = [dict(best[b], runs=runs[b]) for b in batches]
    for row in rows:
        frac = " ".join(f"{k} {v * 100:4.1f}%" for k, v in row["time_fraction"].items())
        print(f"B={row['batch']:4d}  {row['env_steps_per_s']:9.1f} env-steps/s best of {repeats}   ({frac})"
              f"   plans/step {row['plans_per_step']:.4f}", flush=True)
    cost = None
    if len(rows) > 1:
        print(f"B={rows[-1]['batch']} / B={rows[0]['batch']}: "
              f"{rows[-1]['env_steps_per_s'] / rows[0]['env_steps_per_s']:.1f}x env-steps/s")
        cost = step_cost(rows[0], rows[-1])
        if cost is not None:
            print(f"time per step = F + B m with F = {cost['fixed_s'] * 1e3:.2f} ms, m = {cost['per_robot_s'] * 1e6:.0f} us per robot")
    if out:
        path = Path(out)
        path.parent.mkdir(parents=True, exist_ok=True)
        meta = {"timing": f"best of {repeats}, batch sizes taking turns", "cpu_count": os.cpu_count(),
                "frame_rollout": frame_rollout}
        jsonio.write(path, {"meta": meta, "rows": rows, "step_cost": cost}, indent=1)
    return rows


def main(argv=None):
    from grlsnam.invocation import doc_summary
    ap = argparse.ArgumentParser(description=doc_summary(__doc__))
    ap.add_argument("--batches", type=int, nargs="+", default=[1, 16, 128])
    ap.add_argument("--steps", type=int, default=300)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--out", default="results/bench/navigator.json")
    ap.add_argument("--frame-rollout", action="store_true")
    a = ap.parse_args(argv)
    run(a.batches, a.steps, a.out, a.repeats, a.frame_rollout)


if __name__ == "__main__":
    main()
