"""The CLI as a user runs it: outputs written, bad input gives one line and exit 2, nothing written."""

import json
import subprocess
import sys
from pathlib import Path

import pytest

from .conftest import DATA


def run(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "grlsnam", *args], capture_output=True, text=True, cwd=cwd)


def test_generate_then_show(tmp_path):
    out = tmp_path / "g.json"
    r = run("scene", "generate", "--generator", "clutter", "--seed", "4", "--out", str(out))
    assert r.returncode == 0, r.stderr
    assert json.loads(out.read_text())["format"] == "grlsnam-scene/1"
    png = tmp_path / "g.png"
    r = run("scene", "show", str(out), "--out", str(png), "--path")
    assert r.returncode == 0, r.stderr
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_dungeon_convert(tmp_path):
    out = tmp_path / "d.json"
    r = run("scene", "dungeon", str(DATA / "dungeon" / "3.png"), "--out", str(out), "--resolution", "0.1")
    assert r.returncode == 0, r.stderr
    d = json.loads(out.read_text())
    assert d["occupancy"]["png"] == "d.png" and (tmp_path / "d.png").exists()
    assert d["bounds"] == [0.0, 0.0, 64.0, 48.0]


@pytest.mark.parametrize("args, field", [
    (["scene", "generate", "--generator", "gates", "--seed", "-1"], "seed"),
    (["scene", "show", "MISSING.json"], "scene"),
    (["scene", "dungeon", str(DATA / "dungeon" / "1.png"), "--resolution", "-2"], "resolution"),
    (["navigate", "--generator", "gates", "--seed", "1", "--episode-seed", "-1"], "--episode-seed"),
    (["navigate", "--generator", "gates", "--seed", "1", "--t-max", "0"], "--t-max"),
    (["navigate", "--scene", str(DATA / "dungeon" / "1.png")], "scene"),
    (["field", "--generator", "gates", "--seed", "1", "--n", "5000"], "--n"),
    (["field", "--generator", "gates", "--seed", "1", "--half", "nan"], "--half"),
    (["field", "--generator", "gates", "--seed", "1", "--at", "1", "x"], "--at"),
    (["scene", "show", str(DATA / "dungeon" / "1.png"), "--path", "--resolution", "nan"], "--resolution"),
    (["bench", "kernels", "--repeats", "0"], "--repeats"),
    (["navigate", "--generator", "gates", "--seed", "1", "--device", "gpu"], "--device"),
    (["eval", "--suite", "ablation", "--device", "cpu:1"], "--device"),
    (["eval", "--suite", str(DATA / "dungeon")], "is a folder"),
    (["bench", "eval", "--scenes", "0"], "--scenes"),   # ran 2 scenes a method anyway
    (["bench", "eval", "--scenes", "3"], "--scenes"),   # became 2 of 2 splits: 2 scenes, silently
    (["navigate", "--generator", "gates", "--seed", "1", "--resolution", "0.1"], "--resolution"),   # was ignored
])
def test_bad_input_one_line_exit_2_nothing_written(tmp_path, args, field):
    out = tmp_path / ("out.png" if args[0] in ("field", "scene") and args[1:2] != ["dungeon"] else "out.file")
    r = run(*args, "--out", str(out))
    assert r.returncode == 2
    lines = [l for l in r.stderr.splitlines() if l.strip()]
    assert len(lines) == 1 and field in lines[0], r.stderr
    assert not out.exists()


def test_outputs_are_checked_before_any_work(tmp_path):
    afile = tmp_path / "a.txt"
    afile.write_text("x")
    for args in (["navigate", "--generator", "gates", "--seed", "1", "--out", str(afile)],
                 ["navigate", "--generator", "gates", "--seed", "1", "--out", str(afile / "sub")],
                 ["field", "--generator", "gates", "--seed", "1", "--out", str(tmp_path / "noext")],
                 ["eval", "--scenes", str(afile), "--out", str(tmp_path / "e")],
                 ["train", "--out", str(afile)],
                 # a file output that is a folder, or below a file: refused before the work, no .tmp left
                 ["scene", "generate", "--generator", "gates", "--seed", "1", "--out", str(tmp_path)],
                 ["scene", "generate", "--generator", "gates", "--seed", "1", "--out", str(afile / "x.json")],
                 ["bench", "kernels", "--batches", "1", "--out", str(tmp_path)],
                 ["bench", "navigator", "--batches", "1", "--out", str(tmp_path)],
                 ["navigate", "--dungeon", str(tmp_path / "missing.png"), "--out", str(tmp_path / "n")]):
        r = run(*args)
        assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1, (args, r.stderr)
        assert "--out" in r.stderr or "scene" in r.stderr or "--dungeon" in r.stderr
    assert afile.read_text() == "x" and not (tmp_path / "noext").exists() and not (tmp_path / "e").exists()
    assert not list(tmp_path.parent.glob("*.tmp")) and not (tmp_path / "n").exists()
    # a dungeon conversion never overwrites its own map with the raster
    m = tmp_path / "m.png"
    m.write_bytes((DATA / "dungeon" / "1.png").read_bytes())
    r = run("scene", "dungeon", str(m), "--out", str(tmp_path / "m.json"))
    assert r.returncode == 2 and "overwrite" in r.stderr and m.read_bytes() == (DATA / "dungeon" / "1.png").read_bytes()


def test_bad_scene_file_exit_2(tmp_path):
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"format": "grlsnam-scene/1", "name": "x", "bounds": [0, 0, 1, 1],
                               "start": [0.5, 0.5], "goal": [0.8, 0.8],
                               "obstacles": [{"center": [0.2, 0.2], "radius": -1}]}))
    r = run("scene", "show", str(bad), "--out", str(tmp_path / "x.png"))
    assert r.returncode == 2 and "obstacles[0].radius" in r.stderr
    assert not (tmp_path / "x.png").exists()
    # one bad file among several: the error says which
    good = tmp_path / "good.json"
    good.write_text(json.dumps({"format": "grlsnam-scene/1", "name": "g", "bounds": [0, 0, 5, 3], "start": [0.6, 1.5],
                                "goal": [4.4, 1.5], "obstacles": []}))
    r = run("eval", "--scenes", str(good), str(bad), "--methods", "cbf", "--out", str(tmp_path / "e"))
    assert r.returncode == 2 and f"--scenes[1] {bad}: obstacles[0].radius: must be > 0" in r.stderr, r.stderr
    assert not (tmp_path / "e").exists()


def test_demo_writes_pictures(tmp_path):
    r = run("demo", "--out", str(tmp_path / "demo"), "--steps", "450", "--quiet")
    assert r.returncode == 0, r.stderr
    summary = json.loads((tmp_path / "demo" / "demo.json").read_text())
    assert summary["passed_gap"] and summary["min_clearance"] > 0
    for name in ("rollout.png", "trace.png"):
        assert (tmp_path / "demo" / name).stat().st_size > 10_000


@pytest.mark.slow
def test_gradcheck_command_passes():
    r = run("gradcheck", "--json")
    assert r.returncode == 0, r.stdout + r.stderr
    rows = json.loads(r.stdout)
    assert len(rows) >= 14 and all(row["passed"] for row in rows)


def _all_parsers(parser):
    import argparse

    yield parser
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for sub in action.choices.values():
                yield from _all_parsers(sub)


def test_every_option_has_help_and_parser_errors_show_usage():
    from grlsnam.cli import build_parser

    missing = [f"{p.prog} {a.option_strings or a.dest}" for p in _all_parsers(build_parser())
               for a in p._actions if not a.help and a.dest != "help" and not a.choices]
    assert missing == []
    r = run("navigate", "--generator", "gates", "--sed", "1", "--out", "never-written")
    assert r.returncode == 2
    assert r.stderr.startswith("usage: grlsnam ") and "error: unrecognized arguments: --sed" in r.stderr


def test_oversized_world_is_input_error_not_episode_error(tmp_path):
    scene = tmp_path / "wide.json"
    scene.write_text(json.dumps({"format": "grlsnam-scene/1", "name": "wide", "bounds": [0, 0, 1e5, 1e5],
                                 "start": [1, 1], "goal": [5, 5], "obstacles": []}))
    for args in (["eval", "--scenes", str(scene), "--out", str(tmp_path / "e")],
                 ["scene", "show", str(scene), "--path", "--out", str(tmp_path / "w.png")],
                 # the navigator and the local baselines rasterise their walls: was a MemoryError
                 ["navigate", "--scene", str(scene), "--out", str(tmp_path / "e")],
                 ["navigate", "--scene", str(scene), "--method", "cbf", "--out", str(tmp_path / "e")]):
        r = run(*args)
        assert r.returncode == 2 and "bounds" in r.stderr and "cells" in r.stderr, r.stderr
        assert len(r.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "e").exists() and not (tmp_path / "w.png").exists()


def test_navigate_progress_bar_ends_at_100_percent(tmp_path):
    """An episode that ends early ends its bar at 100 % with its termination (a success stopped it
    at 28 %). How this one ends is chaotic; that it ends before the limit is not: t_max allows
    three times the straight run at the slowest adapted speed (2000 steps at least)."""
    r = run("navigate", "--generator", "gates", "--seed", "3", "--out", str(tmp_path / "n"))
    assert r.returncode == 0, r.stderr
    ep = json.loads((tmp_path / "n" / "episode.json").read_text())
    assert ep["steps"] < ep["config"]["t_max"], (ep["termination"], ep["steps"])
    last = r.stderr.replace("\r", "\n").strip().splitlines()[-1]
    assert "100%" in last and ep["termination"] in last, last


def test_device_cpu_runs_and_cuda_is_refused_without_a_gpu(tmp_path):
    """--device cpu runs the navigator on the CPU; --device cuda on a machine without a CUDA device
    is one line naming the flag, exit 2, nothing written (a GPU machine runs it instead)."""
    import warp as wp
    ok = run("navigate", "--generator", "gates", "--seed", "1", "--t-max", "20", "--quiet", "--device", "cpu",
             "--out", str(tmp_path / "cpu"))
    assert ok.returncode == 0, ok.stderr
    assert json.loads((tmp_path / "cpu" / "episode.json").read_text())["steps"] == 20
    if wp.get_cuda_device_count() == 0:
        r = run("navigate", "--generator", "gates", "--seed", "1", "--device", "cuda:0", "--out", str(tmp_path / "gpu"))
        lines = [l for l in r.stderr.splitlines() if l.strip()]
        assert r.returncode == 2 and len(lines) == 1 and "--device" in lines[0] and "no CUDA device" in lines[0]
        assert not (tmp_path / "gpu").exists()


def test_tool_help_is_the_whole_first_paragraph():
    """A python -m tool's --help description is its docstring's whole first paragraph on one line
    (the first line alone stopped mid-sentence in six tools); no tool takes the first line again."""
    from grlsnam.invocation import doc_summary

    assert doc_summary("A first\n  sentence that wraps.\n\nMore text.") == "A first sentence that wraps."
    assert doc_summary(None) == ""
    root = Path(__file__).resolve().parent.parent
    offenders = [str(p.relative_to(root)) for d in ("eval", "training", "grlsnam") for p in (root / d).rglob("*.py")
                 if "__doc__.splitlines()[0]" in p.read_text()]
    assert offenders == []
    # and that paragraph is a whole sentence (two ended "..., then" and "...*.json``):")
    import importlib

    tools = [".".join(p.relative_to(root).with_suffix("").parts) for d in ("eval", "training")
             for p in (root / d).rglob("*.py") if "doc_summary(__doc__)" in p.read_text()]
    assert len(tools) >= 8
    unfinished = [t for t in tools if not doc_summary(importlib.import_module(t).__doc__).endswith(".")]
    assert unfinished == []


def test_tools_refuse_bad_input_in_one_line(tmp_path, capsys):
    """python -m eval.studies.navigator_check, training.dataset and training.rl.curves: bad input is one line
    naming the flag, exit 2, nothing written (the first two gave tracebacks; curves drew an empty
    figure from any JSON file)."""
    from eval.studies import navigator_check as navigator_check
    from training import dataset
    from training.rl import curves

    not_a_record = tmp_path / "scene.json"
    not_a_record.write_text(json.dumps({"name": "a scene, not a run record"}))
    png = tmp_path / "c.png"
    for tool, argv, field in ((navigator_check, ["--n", "0", "--out", str(tmp_path / "n.json")], "--n"),
                              (navigator_check, ["--family", "nope", "--out", str(tmp_path / "n.json")], "family"),
                              (dataset, [str(tmp_path / "missing")], "manifest.json"),
                              (curves, ["--records", str(not_a_record), "--out", str(png)], "not a deep-RL run record")):
        assert tool.main(argv) == 2
        err = [line for line in capsys.readouterr().err.splitlines() if line.strip()]
        assert len(err) == 1 and field in err[0], err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["scene.json"]


def test_scene_show_path_says_when_no_path_exists(tmp_path, capsys):
    from grlsnam.cli import main
    """A scene whose every route is narrower than the ring at its minimum scale: the figure is
    written (exit 0) and a warning says that no path exists, instead of a silent 'wrote'."""
    import numpy as np

    from grlsnam.world.scene import Scene

    wall = Scene("blocked", [0, 0, 6, 3], [0.6, 1.5], [5.4, 1.5], np.array([[3.0, 1.5, 1.9]])).save(tmp_path / "b.json")
    assert main(["scene", "show", str(wall), "--out", str(tmp_path / "b.png"), "--path"]) == 0
    out = capsys.readouterr()
    assert "no feasible path" in out.err and len(out.err.strip().splitlines()) == 1
    assert "none exists" in out.out and (tmp_path / "b.png").is_file()
    assert main(["navigate", "--scene", str(wall), "--method", "rigid-astar", "--out", str(tmp_path / "n"), "--quiet"]) == 0
    assert "no feasible path" in capsys.readouterr().err   # said before the episode, not only after a collision
    opened = Scene("open", [0, 0, 6, 3], [0.6, 1.5], [5.4, 1.5], np.array([[3.0, 0.2, 0.3]])).save(tmp_path / "o.json")
    assert main(["scene", "show", str(opened), "--out", str(tmp_path / "o.png"), "--path"]) == 0
    assert "warning" not in capsys.readouterr().err
