"""The evaluation runner: methods x scenes x trials (x perturbations), deterministic per job,
both cores through a process pool (GRL-SNAM episodes in lockstep batches inside each worker), a
progress bar, results appended to ``episodes.jsonl`` as each
episode ends (``--resume`` skips what is there; a killed run loses only the episodes in flight),
and a crashing episode recorded as an error while the suite goes on.

``backend="ray"`` dispatches the same tasks as Ray tasks (a local Ray instance with ``workers``
CPUs, or the cluster at ``address``): the same jobs, keys, seeds and records; a task whose worker
dies is retried once, then recorded as an error. Traces come back with the records and are
written here, so nothing lands on a worker node's disk (docs/scaling.md).
"""

from __future__ import annotations

import json
import multiprocessing as mp
import os
import shutil
import time
import traceback
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import replace
from pathlib import Path

import numpy as np
from tqdm import tqdm

from grlsnam import jsonio
from grlsnam.distributed import pool_worker_init, ray_tasks

HEAVY = ("log", "rings", "controller_log", "stage_frames")


def load_scene_ref(ref: dict):
    from grlsnam.world.dungeon import load_dungeon
    from grlsnam.world.families import family_scenes
    from grlsnam.world.scene import load_scene

    if "family" in ref:
        return family_scenes(ref["family"], 1, generators=ref.get("generators"), start=ref["index"])[0]
    if "dungeon" in ref:
        return load_dungeon(ref["dungeon"], ref["resolution"])
    return load_scene(ref["scene_file"])


def jitter_start(scene, trial: int, radius: float, seed: int):
    """Trial 0 keeps the start; later trials move it up to ``radius`` m (seeded, kept feasible)."""
    from grlsnam.world.generators import START_MARGIN

    if trial == 0 or radius <= 0:
        return scene
    rng = np.random.default_rng(seed)
    for _ in range(50):
        p = scene.start + rng.uniform(-radius, radius, 2)
        if scene.clearance(p)[0] - scene.start_radius > START_MARGIN:
            return replace(scene, start=p, meta=dict(scene.meta))
    return scene


def _base(job):
    return {"key": job["key"], "split": job["split"], "scene_index": job["scene_index"], "trial": job["trial"],
            "method": job["method"]["name"], "perturbation": job["perturbation"]["name"], "seed": job["seed"],
            "scene_ref": job["scene_ref"]}   # where the scene comes from (grlsnam show finds it again)


class EvalInterrupted(Exception):
    """Ctrl-C during a run: the finished episodes are on disk; ``done`` of ``total`` jobs."""

    def __init__(self, done: int, total: int, path: Path):
        super().__init__(f"interrupted after {done} of {total} episodes")
        self.done, self.total, self.path = done, total, path


def _stop_pool(pool: ProcessPoolExecutor):
    """Cancel what has not started and terminate the workers now (not after their running tasks)."""
    procs = list(getattr(pool, "_processes", {}).values())
    pool.shutdown(wait=False, cancel_futures=True)
    for p in procs:
        if p.is_alive():
            p.terminate()
    for p in procs:
        p.join(timeout=5)


def _error(job, exc, t0):
    rec = _base(job)
    rec.update(success=False, termination="error", error=f"{type(exc).__name__}: {exc}",
               traceback=traceback.format_exc(limit=5), wall_s=time.perf_counter() - t0)
    return rec


def _prepare(job):
    """The job's scene (start jittered, dynamics perturbed) and its sensing noise."""
    from grlsnam.navigation.sensing import SensingNoise

    scene = jitter_start(load_scene_ref(job["scene_ref"]), job["trial"], job["start_jitter"],
                         job.get("start_seed", job["seed"]))
    pert = job["perturbation"]
    sigma = float(pert.get("noise", 0.0))
    noise = SensingNoise.from_level(sigma)
    dyn = float(pert.get("dynamics", 1.0))
    if dyn != 1.0:
        r = scene.robot
        scene.robot = replace(r, gamma_center=r.gamma_center * dyn, gamma_theta=r.gamma_theta * dyn,
                              gamma_scale=r.gamma_scale * dyn, gamma_shape=r.gamma_shape * dyn)
    return scene, noise


def trace_name(key: str) -> str:
    """The file stem of an episode's trace in ``traces/``."""
    return key.replace("|", "__").replace(" ", "_").replace("/", "_")


RETURN_TRACES = "<return>"   # trace_dir of a remote task: the trace travels back in rec["_trace"]


def write_trace(trace_dir, key: str, trace: dict):
    Path(trace_dir).mkdir(parents=True, exist_ok=True)
    name = trace_name(key)
    tmp = Path(trace_dir) / (name + ".json.tmp")
    tmp.write_text(jsonio.dumps(trace))
    os.replace(tmp, Path(trace_dir) / (name + ".json"))


def _finish(job, scene, ep, trace_dir, wall):
    from grlsnam.world.any_angle import reference_length
    from grlsnam.navigation.metrics import add_record_metrics

    add_record_metrics(ep, scene, reference_length(scene))
    trace = None
    if trace_dir and "log" in ep and job["trial"] == 0:
        trace = {k: ep[k] for k in ("scene", "method", "termination", "steps", "log", "mapping_ratio", "rings",
                                    "stage_frames") if k in ep}
        if trace_dir != RETURN_TRACES:
            write_trace(trace_dir, job["key"], trace)
    rec = {k: v for k, v in ep.items() if k not in HEAVY}
    if trace is not None and trace_dir == RETURN_TRACES:
        rec["_trace"] = trace
    rec.update(_base(job))
    rec["method_kind"] = job["method"]["method"]
    rec["wall_s"] = wall
    rec["error"] = None
    return rec


def _meta_policy(job):
    path = job["method"].get("meta_policy")
    if not path:
        return None
    from grlsnam.learning.choice import load_meta_policy

    return load_meta_policy(path)


def episode_settings(job: dict, noise):
    """The EpisodeSettings of ``job``: its level's sensing ``noise`` and velocity kicks, the method
    entry's switches, meta-policy and parameters."""
    from grlsnam.methods import EpisodeSettings

    return EpisodeSettings(noise=noise, velocity_noise=float(job["perturbation"].get("noise", 0.0)),
                           switches=job["method"]["navigator"], meta_policy=_meta_policy(job),
                           params=job["method"].get("params"))


def run_job(job: dict, trace_dir: str | None = None) -> dict:
    """One episode; never raises (an exception becomes an ``error`` record)."""
    t0 = time.perf_counter()
    try:
        from grlsnam.methods import get

        scene, noise = _prepare(job)
        ep = get(job["method"]["method"]).run_one(scene, job["seed"], episode_settings(job, noise))
        return _finish(job, scene, ep, trace_dir, time.perf_counter() - t0)
    except Exception as exc:  # noqa: BLE001 - the suite goes on
        return _error(job, exc, t0)


def run_prepared(batch: list[dict], scenes: list, noise) -> list[dict]:
    """The episodes of jobs of one method entry and perturbation in one call of the method's ``run``
    (a batched method steps them in lockstep), on their prepared ``scenes`` (``_prepare``: start
    jittered, dynamics perturbed) with the level's sensing ``noise`` and the jobs' seeds."""
    from grlsnam.methods import get

    return get(batch[0]["method"]["method"]).run(scenes, [j["seed"] for j in batch], episode_settings(batch[0], noise))


def run_batch(batch: list[dict], trace_dir: str | None = None) -> list[dict]:
    """Jobs of one batched method entry and perturbation as one lockstep batch (the results equal
    single runs: robots never interact). Falls back to one job at a time on any error."""
    t0 = time.perf_counter()
    try:
        prepared = [_prepare(j) for j in batch]
        if len({repr(s.robot) for s, _ in prepared}) > 1:
            raise ValueError("mixed robot parameters")
        eps = run_prepared(batch, [s for s, _ in prepared], prepared[0][1])
        wall = (time.perf_counter() - t0) / len(batch)
        return [_finish(j, s, ep, trace_dir, wall) for j, (s, _), ep in zip(batch, prepared, eps)]
    except Exception:  # noqa: BLE001
        return [run_job(j, trace_dir) for j in batch]


def plan_tasks(todo: list[dict], batch_size: int) -> list[list[dict]]:
    """Jobs of a batched method (GRL-SNAM) grouped (same method entry and perturbation) into
    batches; others one per task."""
    from grlsnam.methods import get

    groups, tasks = {}, []
    for j in todo:
        if batch_size > 1 and get(j["method"]["method"]).batched:
            groups.setdefault((j["method"]["name"], j["perturbation"]["name"]), []).append(j)
        else:
            tasks.append([j])
    for g in groups.values():
        tasks += [g[i:i + batch_size] for i in range(0, len(g), batch_size)]
    return tasks


def run_task(task: list[dict], trace_dir: str | None = None) -> list[dict]:
    from grlsnam.device import ENV, select
    if os.environ.get(ENV):   # the parent's --device (pool workers inherit it; on a Ray cluster set it on the nodes)
        select(None)
    if len(task) > 1:
        return run_batch(task, trace_dir)
    return [run_job(task[0], trace_dir)]


class SuccessTally:
    """The eval bar's running count, kept as episodes end (not recounted over every record at each
    one): successes so far, overall and per method (the first few), e.g.
    ``41/60 solved (grlsnam 20/20, cbf 4/20, ...)``."""

    def __init__(self, records=()):
        self.by: dict = {}
        for r in records:
            self.add(r)

    def add(self, rec: dict):
        s, n = self.by.get(rec["method"], (0, 0))
        self.by[rec["method"]] = (s + bool(rec.get("success")), n + 1)

    def __str__(self) -> str:
        total = sum(s for s, _ in self.by.values()), sum(n for _, n in self.by.values())
        per = ", ".join(f"{m} {s}/{n}" for m, (s, n) in list(self.by.items())[:4]) + (", ..." if len(self.by) > 4 else "")
        return f"{total[0]}/{total[1]} solved ({per})"


def read_done(path: Path) -> dict:
    done = {}
    if path.exists():
        for line in path.read_text().splitlines():
            line = line.strip()
            if not line:
                continue
            try:
                rec = json.loads(line)
            except json.JSONDecodeError:
                continue  # a line cut by a kill: that episode runs again
            done[rec["key"]] = rec
    return done


def reusable(rec: dict, job: dict | None) -> bool:
    """A record is reused on ``--resume`` only if its job is still in the suite, is the same work
    (the digest matches) and did not end in an error (errors are retried)."""
    return job is not None and rec.get("digest") == job["digest"] and rec.get("termination") != "error"


def _worker_failed(task, exc) -> list[dict]:
    recs = []
    for j in task:
        rec = _base(j)
        rec.update(success=False, termination="error", error=f"worker failed: {type(exc).__name__}: {exc}")
        recs.append(rec)
    return recs


def _run_pool(tasks, trace_dir, write, workers: int):
    pool = ProcessPoolExecutor(max_workers=workers, mp_context=mp.get_context("spawn"),
                               initializer=pool_worker_init, initargs=(os.getpid(),))
    try:
        futs = {pool.submit(run_task, task, trace_dir): task for task in tasks}
        for f in as_completed(futs):
            try:
                recs = f.result()
            except Exception as exc:  # a worker died
                recs = _worker_failed(futs[f], exc)
            for rec in recs:
                write(rec)
    except BaseException:
        _stop_pool(pool)
        raise
    pool.shutdown(wait=True)


def _run_ray(tasks, write, workers: int, address: str | None):
    def done(i, recs, exc):
        for rec in (_worker_failed(tasks[i], exc) if exc is not None else recs):
            write(rec)

    ray_tasks(run_task, [(task, RETURN_TRACES) for task in tasks], done, workers, address)


def run_jobs(jobs: list[dict], out_dir, workers: int = 2, resume: bool = False, progress: bool = True,
             batch_size: int = 6, backend: str = "pool", address: str | None = None) -> list[dict]:
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    path = out / "episodes.jsonl"
    if not resume:  # a fresh run: nothing of an earlier run in this folder may pass for its own
        if path.exists():
            path.unlink()
        shutil.rmtree(out / "traces", ignore_errors=True)
    by_key = {j["key"]: j for j in jobs}
    done = read_done(path) if resume else {}
    # keep only records of this very work: another scene, method config or seed under the same
    # name, records of jobs no longer in the suite, and errors are dropped (and run again)
    done = {k: r for k, r in done.items() if reusable(r, by_key.get(k))}
    if resume and path.exists():
        # rewrite without them and without a line cut by a kill, so that appends start on a clean line
        tmp = path.with_name(path.name + ".tmp")
        tmp.write_text("".join(jsonio.dumps(r) + "\n" for r in done.values()))
        os.replace(tmp, path)
    todo = [j for j in jobs if j["key"] not in done]
    trace_dir = str(out / "traces")
    if resume and (out / "traces").is_dir():  # traces of work no longer in the run go with its records
        keep = {trace_name(k) for k in done}
        for f in (out / "traces").glob("*.json"):
            if f.stem not in keep:
                f.unlink()
    bar = tqdm(total=len(jobs), initial=len(jobs) - len(todo), desc="eval", unit="ep", disable=not progress)
    tally = SuccessTally(done.values())   # the episodes a --resume reuses count too
    with open(path, "a") as fh:
        def write(rec):
            trace = rec.pop("_trace", None)
            if trace is not None:
                write_trace(trace_dir, rec["key"], trace)
            rec["digest"] = by_key[rec["key"]]["digest"]
            fh.write(jsonio.dumps(rec) + "\n")
            fh.flush()
            done[rec["key"]] = rec
            tally.add(rec)
            bar.update(1)
            bar.set_postfix_str(f"{tally}; last: {rec['method']} {rec['termination']}")

        tasks = plan_tasks(todo, batch_size)
        try:
            if backend == "ray":
                if tasks:
                    _run_ray(tasks, write, workers, address)
            elif workers <= 1:
                for task in tasks:
                    for rec in run_task(task, trace_dir):
                        write(rec)
            elif tasks:
                _run_pool(tasks, trace_dir, write, workers)
        except KeyboardInterrupt:
            bar.close()
            raise EvalInterrupted(sum(k in done for k in by_key), len(jobs), path) from None
    bar.close()
    return [done[j["key"]] for j in jobs if j["key"] in done]
