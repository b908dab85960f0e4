"""StageNav benchmark: env-steps/s of the batched VecEnv against the same number of single
environments in SB3's DummyVecEnv (one process) and SubprocVecEnv (one process each).

    grlsnam bench env [--controls kin coeff] [--envs 1 8 32] [--steps 200] [--repeats 2]

An env-step is one decision (``action_repeat`` = 5 physics steps) of one environment, under
uniform random actions on ``train`` scenes (episodes reset as they end, as in training). Each
configuration runs ``repeats`` times, taking turns, and the best run counts (this machine's speed
drifts); a short warm-up comes first. SubprocVecEnv runs for 2..8 environments only (one process
of ~0.5 GB each).
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from grlsnam import jsonio
from grlsnam.envs import EnvConfig, ScenePool, StageNavEnv
from grlsnam.envs.vec_env import StageNavVecEnv

KINDS = ("batched", "dummy", "subproc")
SUBPROC_MAX = 8   # SubprocVecEnv: one process (Warp + torch, ~0.5 GB) per environment; not beyond 8 here


def _make(kind: str, control: str, n: int, pool_n: int = 50):
    cfg = EnvConfig(control=control)
    if kind == "batched":
        return StageNavVecEnv(ScenePool.family_range("train", 0, pool_n), cfg, n_envs=n, seed=0)
    from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv

    fns = [lambda i=i: StageNavEnv(ScenePool.family_range("train", 0, pool_n), config=cfg) for i in range(n)]
    return DummyVecEnv(fns) if kind == "dummy" else SubprocVecEnv(fns, start_method="fork")


def bench(kind: str, control: str, n: int, steps: int) -> dict:
    env = _make(kind, control, n)
    env.seed(0)
    env.reset()
    rng = np.random.default_rng(0)
    dim = env.action_space.shape[0]
    for _ in range(3):   # warm-up (first sensing, kernel loads)
        env.step(rng.uniform(-1, 1, (n, dim)).astype(np.float32))
    t0 = time.perf_counter()
    for _ in range(steps):
        env.step(rng.uniform(-1, 1, (n, dim)).astype(np.float32))
    wall = time.perf_counter() - t0
    env.close()
    return {"kind": kind, "control": control, "n_envs": n, "steps": steps, "wall_s": wall,
            "env_steps_per_s": n * steps / wall}


def format_rows(rows: list) -> str:
    lines = ["| control | n_envs | batched VecEnv | DummyVecEnv | SubprocVecEnv | batched / dummy |", "|---|---|---|---|---|---|"]
    by = {}
    for r in rows:
        by.setdefault((r["control"], r["n_envs"]), {})[r["kind"]] = r["env_steps_per_s"]
    for (c, n), v in by.items():
        ratio = f"{v['batched'] / v['dummy']:.2f}" if "batched" in v and "dummy" in v else "—"
        cells = [f"{v[k]:.0f}" if k in v else "—" for k in KINDS]
        lines.append(f"| {c} | {n} | " + " | ".join(cells) + f" | {ratio} |")
    return "\n".join(lines)


def run(controls=("kin", "coeff"), envs=(1, 8, 32), steps: int = 200, repeats: int = 2,
        out: str | None = "results/bench/env.json", kinds=KINDS) -> list:
    best = {}
    for r in range(repeats):
        for c in controls:
            for n in envs:
                for k in kinds:
                    if k == "subproc" and not 1 < n <= SUBPROC_MAX:
                        continue
                    res = bench(k, c, n, steps)
                    key = (k, c, n)
                    if key not in best or res["env_steps_per_s"] > best[key]["env_steps_per_s"]:
                        best[key] = res
                    print(f"  run {r + 1}/{repeats}  {c:5s} n={n:3d} {k:8s} {res['env_steps_per_s']:9.1f} env-steps/s",
                          flush=True)
    rows = list(best.values())
    if out:
        Path(out).parent.mkdir(parents=True, exist_ok=True)
        jsonio.write(out, {"rows": rows, "steps": steps, "repeats": repeats}, indent=1)
    print(format_rows(rows))
    return rows
