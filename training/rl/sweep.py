"""``grlsnam sweep-rl``: algorithm x control x seed training runs of the deep-RL baselines, each in
its own folder ``OUT/{algo}-{control}-s{seed}`` (a ``grlsnam train-rl`` run), side by side in a
process pool or as Ray tasks (``--backend ray``, a local instance or ``--address`` of a cluster
whose nodes share OUT). Every run is started with resume on, so a run that was cut off (or whose
Ray worker died: one retry) continues from its last checkpoint. ``OUT/sweep.json`` and
``OUT/sweep.md`` collect the records of this call's runs as they finish. Ctrl-C: no queued run
starts and, on the process pool, each running one checkpoints (:class:`SweepInterrupted`; Ray
cancels its tasks, whose runs go back to their last periodic checkpoint); the same call continues.
"""

from __future__ import annotations

import multiprocessing as mp
import os
import signal
import sys
import time
from concurrent.futures import ProcessPoolExecutor, as_completed

from grlsnam import jsonio
from grlsnam.distributed import check_backend, pool_worker_init, ray_tasks
from grlsnam.errors import check_output_folder

from .train_rl import check_algo_kwargs, validate_config


class SweepInterrupted(KeyboardInterrupt):
    """Ctrl-C during a sweep: ``finished`` of ``total`` runs ended; the running ones checkpointed."""

    def __init__(self, finished: int, total: int):
        super().__init__(finished, total)
        self.finished, self.total = finished, total


_RUNNING = False    # in a pool worker: a run is under way (SIGTERM then checkpoints it, see _stop_on_sigterm)
_STOPPING = False   # in a pool worker: the sweep was interrupted; a run taken from the queue now does not start


def run_one(algo: str, control: str, seed: int, config: dict, out: str) -> dict:
    """One training run (resumes its folder if it holds a checkpoint of this very run)."""
    from .train_rl import train_rl

    global _RUNNING
    if _STOPPING:   # queued before the interrupt: the pool hands it over anyway
        raise KeyboardInterrupt
    cfg = {**config, "seed": int(seed)}
    t0 = time.perf_counter()
    _RUNNING = True
    try:
        summary = train_rl(algo, control, cfg, out, resume=True, progress=False,
                           command=f"grlsnam sweep-rl (run {algo}-{control}, seed {seed}, folder {out})")
    finally:
        _RUNNING = False
    return {"algo": algo, "control": control, "seed": int(seed), "folder": str(out), **summary,
            "sweep_wall_s": round(time.perf_counter() - t0, 1)}


def _stop_on_sigterm(signum, frame):
    """A pool worker's SIGTERM, once: the running run stops as under Ctrl-C (train_rl checkpoints
    it) and no later run starts; a second SIGTERM cannot cut the checkpoint short (only SIGKILL,
    after the parent's grace period, can). An idle worker exits when the pool tells it to."""
    global _STOPPING
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    _STOPPING = True
    if _RUNNING:
        raise KeyboardInterrupt


def _stop_runs(pool: ProcessPoolExecutor, grace_s: float = 120.0):
    """Ctrl-C: no queued run starts, each running one checkpoints and stops (SIGTERM), and the
    workers are gone before the sweep returns (killed if a checkpoint takes over ``grace_s``).
    A second Ctrl-C meanwhile is ignored: it would cut the checkpoints short."""
    procs = list(getattr(pool, "_processes", {}).values())
    before = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        pool.shutdown(wait=False, cancel_futures=True)
        alive = [p for p in procs if p.is_alive()]
        print(f"sweep-rl: stopping: the running runs save a checkpoint ({len(alive)} workers)", file=sys.stderr,
              flush=True)
        for p in alive:
            p.terminate()   # SIGTERM; a process already gone is no error
        deadline = time.monotonic() + grace_s
        for p in procs:
            p.join(timeout=max(0.0, deadline - time.monotonic()))
            if p.is_alive():
                p.kill()
    finally:
        signal.signal(signal.SIGINT, before)


def _lines(rows: list[dict]) -> list[str]:
    L = ["| algorithm | control | seed | env-steps | wall (s) | best eval success | best eval SPL | normalised AUC | "
         "env-steps to 50 % |", "|---|---|---|---|---|---|---|---|---|"]
    for r in sorted(rows, key=lambda r: (r["algo"], r["control"], r["seed"])):
        if "error" in r:
            L.append(f"| {r['algo']} | {r['control']} | {r['seed']} | error: {r['error']} |||||| ")
            continue
        b, se = r.get("best") or {}, r.get("sample_efficiency") or {}
        L.append(f"| {r['algo']} | {r['control']} | {r['seed']} | {r['timesteps']} | {r['wall_s']} | "
                 f"{b.get('success_rate', 0):.2f} | {b.get('mean_spl', 0):.2f} | {se.get('normalised_auc') or 0:.3f} | "
                 f"{'—' if se.get('steps_to_50pct') is None else se['steps_to_50pct']} |")
    return L


def sweep(algos, controls, seeds, configs: dict, out_dir, backend: str = "pool", workers: int = 2,
          address: str | None = None, timesteps: int | None = None) -> list[dict]:
    """``configs[algo]``: the RL config of each algorithm (checked before any run starts)."""
    configs = {a: validate_config(dict(configs[a])) for a in algos}
    for a in algos:
        check_algo_kwargs(a, configs[a]["algo_kwargs"])
    if timesteps is not None:
        configs = {a: {**c, "total_timesteps": int(timesteps)} for a, c in configs.items()}
    out = check_output_folder("--out", out_dir)
    check_backend(backend, address)
    runs = [(a, c, s) for a in algos for c in controls for s in seeds]
    out.mkdir(parents=True, exist_ok=True)
    rows: list[dict] = []

    def done(spec, result=None, exc=None):
        a, c, s = spec
        rows.append(result if exc is None else {"algo": a, "control": c, "seed": s, "error": f"{type(exc).__name__}: {exc}"})
        jsonio.write(out / "sweep.json", {"runs": rows, "configs": configs}, indent=1)
        (out / "sweep.md").write_text("\n".join(_lines(rows)) + "\n")
        print(f"sweep-rl: {len(rows)}/{len(runs)} {a}-{c} seed {s}: " + ("done" if exc is None else f"error ({exc})"),
              flush=True)

    folder = {spec: str(out / f"{spec[0]}-{spec[1]}-s{spec[2]}") for spec in runs}
    try:
        if backend == "ray":
            ray_tasks(run_one, [(*spec, configs[spec[0]], folder[spec]) for spec in runs],
                      lambda i, result, exc: done(runs[i], result, exc), workers, address)
        elif workers <= 1:
            for spec in runs:
                try:
                    done(spec, run_one(*spec, configs[spec[0]], folder[spec]))
                except Exception as exc:  # noqa: BLE001 - recorded, the sweep goes on (as in the pool and on Ray)
                    done(spec, exc=exc)
        else:
            pool = ProcessPoolExecutor(max_workers=workers, mp_context=mp.get_context("spawn"),
                                       initializer=pool_worker_init, initargs=(os.getpid(), _stop_on_sigterm))
            try:
                futs = {pool.submit(run_one, *spec, configs[spec[0]], folder[spec]): spec for spec in runs}
                for f in as_completed(futs):
                    try:
                        done(futs[f], f.result())
                    except Exception as exc:  # noqa: BLE001
                        done(futs[f], exc=exc)
            except BaseException:
                _stop_runs(pool)
                raise
            pool.shutdown(wait=True)
    except KeyboardInterrupt:
        raise SweepInterrupted(len(rows), len(runs)) from None
    return rows
