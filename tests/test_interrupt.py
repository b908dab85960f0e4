"""Evaluation under interruption and reuse: Ctrl-C stops the run (queued work cancelled) and keeps what finished,
workers die with their parent, resume keys carry a digest of what determines the episode, error
records are retried, every results file is strict JSON."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from eval.runner import read_done, run_jobs
from eval.suite import jobs, suite_from_dict
from grlsnam import jsonio

# the local baseline's episodes come first and finish in about a second each; the two GRL-SNAM
# batches (6 lockstep episodes each) come last and take many seconds: a signal sent after the
# second finished episode always lands in the middle of the run
SUITE = {"format": "grlsnam-suite/1", "name": "intr",
         "splits": [{"name": "test-id", "family": "test-id", "n": 6, "generators": ["clutter", "gates"]}],
         "methods": ["potential-field", "grlsnam"], "trials": 2}


def _children(pid: int) -> list[int]:
    r = subprocess.run(["pgrep", "-P", str(pid)], capture_output=True, text=True)
    return [int(p) for p in r.stdout.split()]


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    try:  # a zombie is dead too
        return Path(f"/proc/{pid}/stat").read_text().split()[2] != "Z"
    except OSError:
        return False


def _start(tmp_path, name="s.json"):
    (tmp_path / name).write_text(json.dumps(SUITE))
    out = tmp_path / "out"
    # a shell's background job inherits SIGINT ignored (and Python then keeps it ignored): give the
    # run the default disposition, as an interactive terminal would
    proc = subprocess.Popen([sys.executable, "-m", "grlsnam", "eval", "--suite", str(tmp_path / name), "--out", str(out),
                             "--workers", "2"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    path = out / "episodes.jsonl"
    t0 = time.time()
    while time.time() - t0 < 240:  # wait for a few finished episodes
        if path.exists() and len(path.read_text().splitlines()) >= 2:
            break
        time.sleep(0.2)
    workers = _children(proc.pid)
    return proc, out, workers


def _kill(pids):
    for p in pids:
        try:
            os.kill(p, signal.SIGKILL)
        except ProcessLookupError:
            pass


def test_ctrl_c_stops_the_run_keeps_episodes_and_says_how_to_resume(tmp_path):
    proc, out, workers = _start(tmp_path)
    try:
        assert workers, "the pool has worker processes"
        at_signal = len(read_done(out / "episodes.jsonl"))
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=120)  # a hang guard, not a timing assertion
        assert proc.returncode == 130
        said = [l for l in err.splitlines() if l.startswith("grlsnam:")]
        assert len(said) == 1 and "--resume" in said[0] and "Traceback" not in err, err
        kept = read_done(out / "episodes.jsonl")
        # queued work was cancelled, not finished first (the old behaviour ran every queued job):
        # at most the tasks in flight at the signal may still have landed
        total = len(jobs(suite_from_dict(SUITE, base=None)))
        assert at_signal <= len(kept) < total and len(kept) - at_signal <= 2 * 6
        for _ in range(40):
            if not any(_alive(p) for p in workers):
                break
            time.sleep(0.25)
        assert not any(_alive(p) for p in workers), "workers die with the run"
    finally:
        proc.kill()
        _kill(workers)
    # the interrupted run resumes to the end, every job recorded once
    r = subprocess.run([sys.executable, "-m", "grlsnam", "eval", "--suite", str(tmp_path / "s.json"), "--out", str(out),
                        "--workers", "2", "--resume"], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    done = [json.loads(l) for l in (out / "episodes.jsonl").read_text().splitlines()]
    assert len(done) == len({d["key"] for d in done}) == len(jobs(suite_from_dict(SUITE, base=None)))


def test_sigkill_of_the_main_process_takes_the_workers_with_it(tmp_path):
    proc, _, workers = _start(tmp_path)
    try:
        assert workers
        proc.kill()
        proc.wait(timeout=60)
        for _ in range(240):  # the workers' parent watch polls every 0.5 s; this only bounds a hang
            if not any(_alive(p) for p in workers):
                break
            time.sleep(0.25)
        assert not any(_alive(p) for p in workers), "orphaned workers"
    finally:
        _kill(workers)


def _scene(tmp_path, name, seed):
    p = tmp_path / name
    r = subprocess.run([sys.executable, "-m", "grlsnam", "scene", "generate", "--generator", "gates", "--seed", str(seed),
                        "--out", str(p)], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    return p


def test_resume_keys_identify_the_work_scene_swap(tmp_path):
    a, b = _scene(tmp_path, "a.json", 5), _scene(tmp_path, "b.json", 6)
    suite_a = suite_from_dict({"format": "grlsnam-suite/1", "name": "x", "splits": [{"name": "s", "scenes": [str(a)]}],
                               "methods": ["potential-field"]}, base=None)
    suite_b = suite_from_dict({"format": "grlsnam-suite/1", "name": "x", "splits": [{"name": "s", "scenes": [str(b)]}],
                               "methods": ["potential-field"]}, base=None)
    ja, jb = jobs(suite_a), jobs(suite_b)
    assert ja[0]["key"] != jb[0]["key"], "the key carries a digest of the scene's content"
    ra = run_jobs(ja, tmp_path / "r", workers=1, progress=False)
    rb = run_jobs(jb, tmp_path / "r", workers=1, resume=True, progress=False)
    assert ra[0]["scene"] != rb[0]["scene"] and rb[0]["scene"] == json.loads(b.read_text())["name"]
    assert len(read_done(tmp_path / "r" / "episodes.jsonl")) == 1, "the stale record is dropped"
    # the same content under another path is the same work: reused, not rerun
    c = tmp_path / "c.json"
    c.write_bytes(b.read_bytes())
    suite_c = suite_from_dict({"format": "grlsnam-suite/1", "name": "x", "splits": [{"name": "s", "scenes": [str(c)]}],
                               "methods": ["potential-field"]}, base=None)
    rc = run_jobs(jobs(suite_c), tmp_path / "r", workers=1, resume=True, progress=False)
    assert rc[0]["wall_s"] == rb[0]["wall_s"]


def test_error_records_are_retried_on_resume(tmp_path):
    a = _scene(tmp_path, "a.json", 5)
    suite = suite_from_dict({"format": "grlsnam-suite/1", "name": "x", "splits": [{"name": "s", "scenes": [str(a)]}],
                             "methods": ["potential-field"]}, base=None)
    js = jobs(suite)
    path = tmp_path / "r" / "episodes.jsonl"
    path.parent.mkdir()
    path.write_text(json.dumps({"key": js[0]["key"], "termination": "error", "error": "boom", "method": "potential-field",
                                "success": False}) + "\n")
    recs = run_jobs(js, tmp_path / "r", workers=1, resume=True, progress=False)
    assert recs[0]["error"] is None and recs[0]["termination"] != "error"


def test_results_files_are_strict_json(tmp_path):
    assert jsonio.dumps({"a": float("inf"), "b": [float("nan"), 1.5]}) == '{"a": null, "b": [null, 1.5]}'
    a = _scene(tmp_path, "a.json", 5)
    suite = suite_from_dict({"format": "grlsnam-suite/1", "name": "x", "splits": [{"name": "s", "scenes": [str(a)]}],
                             "methods": ["potential-field", "rigid-astar"]}, base=None)
    run_jobs(jobs(suite), tmp_path / "r", workers=1, progress=False)

    def no_constants(tok):
        raise ValueError(f"non-standard JSON constant {tok}")

    for line in (tmp_path / "r" / "episodes.jsonl").read_text().splitlines():
        json.loads(line, parse_constant=no_constants)
    with pytest.raises(ValueError):
        json.loads('{"x": Infinity}', parse_constant=no_constants)
