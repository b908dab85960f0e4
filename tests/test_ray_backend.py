"""The Ray backend of the evaluation runner: the same records as the process pool, a worker
killed mid-run is retried and every job is recorded once, a clear error without Ray."""

import json
import os
import signal
import threading
import time

import pytest

ray = pytest.importorskip("ray")

from eval.runner import read_done, run_jobs  # noqa: E402
from eval.suite import jobs, suite_from_dict  # noqa: E402

VOLATILE = {"wall_s"}


def suite(n=2, methods=("grlsnam", "potential-field", "deform-astar")):
    return suite_from_dict({"format": "grlsnam-suite/1", "name": "ray-small",
                            "splits": [{"name": "test-id", "family": "test-id", "n": n, "generators": ["clutter"]}],
                            "methods": list(methods)}, base=None)


def _same(a: dict, b: dict):
    assert a.keys() == b.keys()
    for k in a:
        assert {f: v for f, v in a[k].items() if f not in VOLATILE} == \
               {f: v for f, v in b[k].items() if f not in VOLATILE}, k


@pytest.fixture(scope="module")
def local_ray():
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False, configure_logging=False)
    yield ray
    ray.shutdown()


def test_ray_records_equal_the_process_pool(tmp_path, local_ray):
    js = jobs(suite(n=1))
    run_jobs(js, tmp_path / "pool", workers=2, progress=False)
    run_jobs(js, tmp_path / "ray", workers=2, progress=False, backend="ray")
    pool = read_done(tmp_path / "pool" / "episodes.jsonl")
    by_ray = read_done(tmp_path / "ray" / "episodes.jsonl")
    _same(pool, by_ray)
    # the navigator's traces travel back with the records and land in this run's folder
    assert sorted(p.name for p in (tmp_path / "ray" / "traces").glob("*.json")) == \
           sorted(p.name for p in (tmp_path / "pool" / "traces").glob("*.json")) != []


def _kill_one_worker(stop: threading.Event, killed: list):
    """Kill the first Ray worker process that is running an episode (once)."""
    import psutil

    while not stop.is_set() and not killed:
        for p in psutil.process_iter(["cmdline"]):
            cmd = " ".join(p.info["cmdline"] or [])
            if "ray::run_task" in cmd:
                time.sleep(1.0)   # let it get into the episode
                try:
                    os.kill(p.pid, signal.SIGKILL)
                    killed.append(p.pid)
                except ProcessLookupError:
                    continue
                return
        time.sleep(0.05)


def test_a_killed_worker_is_retried_and_every_job_recorded_once(tmp_path, local_ray):
    # a GRL-SNAM batch of 3 episodes: a task of several seconds, so the kill lands inside it
    js = jobs(suite(n=3, methods=("grlsnam",)))
    stop, killed = threading.Event(), []
    killer = threading.Thread(target=_kill_one_worker, args=(stop, killed), daemon=True)
    killer.start()
    run_jobs(js, tmp_path, workers=2, progress=False, backend="ray")
    stop.set()
    killer.join(timeout=5)
    assert killed, "no worker was killed: the test did not test the retry"
    lines = [json.loads(line) for line in (tmp_path / "episodes.jsonl").read_text().splitlines()]
    keys = [r["key"] for r in lines]
    assert sorted(keys) == sorted(j["key"] for j in js)          # every job, once
    assert all(r["termination"] != "error" for r in lines)        # the retry finished the killed one


def test_without_ray_the_backend_is_a_one_line_error(monkeypatch, tmp_path, capsys):
    import builtins

    from grlsnam.cli import main

    real = builtins.__import__

    def no_ray(name, *a, **kw):
        if name == "ray" or name.startswith("ray."):
            raise ImportError("no ray")
        return real(name, *a, **kw)

    monkeypatch.setattr(builtins, "__import__", no_ray)
    rc = main(["eval", "--suite", "default", "--backend", "ray", "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err
    assert rc == 2 and "pip install 'grlsnam[distributed]'" in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "o").exists()
    assert main(["eval", "--suite", "default", "--address", "x:1", "--out", str(tmp_path / "o")]) == 2


def test_an_address_that_cannot_be_joined_is_refused_before_anything_is_written(tmp_path, capsys, monkeypatch):
    """--address: a malformed one, ray:// without Ray Client, or nothing listening there is one line,
    exit 2, no output (they gave tracebacks, or Ray retried the head for minutes, after an empty
    episodes.jsonl was written); a listening HOST:PORT passes the check."""
    import importlib.util
    import socket

    from grlsnam.cli import main

    real_find_spec = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec", lambda name, *a: None if name == "grpc" else real_find_spec(name, *a))
    closed = socket.socket()
    closed.bind(("127.0.0.1", 0))
    free = closed.getsockname()[1]
    closed.close()   # a port nothing listens on
    for address, said in (("garbage", "must be auto, HOST:PORT"), ("", "must be auto"), ("head:port", "must be auto"),
                          ("::1:6379", "in brackets"),
                          ("ray://head:10001", "ray[client]"), (f"127.0.0.1:{free}", "nothing answers at")):
        rc = main(["eval", "--suite", "ablation", "--backend", "ray", "--address", address, "--out", str(tmp_path / "o")])
        err = capsys.readouterr().err.strip().splitlines()
        assert rc == 2 and len(err) == 1 and "--address" in err[0] and said in err[0], (address, err)
        assert not (tmp_path / "o").exists()
    from grlsnam.distributed import check_address

    with socket.socket() as listening:
        listening.bind(("127.0.0.1", 0))
        listening.listen()
        check_address(f"127.0.0.1:{listening.getsockname()[1]}")
        check_address("auto")


def test_rl_sweep_runs_each_combination_in_its_folder(tmp_path, local_ray):
    from tests.test_train_rl import tiny
    from training.rl.sweep import sweep

    rows = sweep(["ppo"], ["kin", "dyn"], [0], {"ppo": tiny("ppo", 128)}, tmp_path, backend="ray", workers=2)
    assert sorted((r["control"], r["seed"]) for r in rows) == [("dyn", 0), ("kin", 0)]
    assert all("error" not in r and r["timesteps"] >= 128 for r in rows)
    for c in ("kin", "dyn"):
        assert (tmp_path / f"ppo-{c}-s0" / "best.zip").is_file()
    saved = json.loads((tmp_path / "sweep.json").read_text())
    assert len(saved["runs"]) == 2 and "| ppo | kin | 0 |" in (tmp_path / "sweep.md").read_text()
    # again: every run resumes its finished folder (nothing is trained or evaluated twice)
    before = json.loads((tmp_path / "ppo-kin-s0" / "state.json").read_text())["rows"]
    again = sweep(["ppo"], ["kin"], [0], {"ppo": tiny("ppo", 128)}, tmp_path, backend="pool", workers=1)
    assert again[0]["timesteps"] == rows[[r["control"] for r in rows].index("kin")]["timesteps"]
    assert json.loads((tmp_path / "ppo-kin-s0" / "state.json").read_text())["rows"] == before
