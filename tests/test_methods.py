"""The method contract (grlsnam.methods): every consumer asks the registry, so a method of one's own
is one file plus one registration, and it runs through ``grlsnam eval`` and the report like a
built-in one."""

import csv
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from grlsnam import methods
from grlsnam.errors import GrlsnamInputError
from grlsnam.world.scene import Scene

ROOT = Path(__file__).resolve().parent.parent

TOY = '''
"""A toy method: straight to the goal at a constant speed, sensing nothing."""
import numpy as np

from grlsnam.errors import GrlsnamInputError
from grlsnam.methods import Method, register
from grlsnam.navigation.episode import summarize


class StraightLine(Method):
    name = "toy-straight"
    summary = "straight to the goal, blind"

    def check_params(self, params, where, base=None):
        if not isinstance(params, dict) or set(params) - {"speed"}:
            raise GrlsnamInputError(where, params, 'takes {"speed": m/s}')
        return dict(params)

    def run(self, scenes, seeds, settings):
        speed = (settings.params or {}).get("speed", 0.5)
        out = []
        for scene in scenes:
            d = scene.goal - scene.start
            n = int(np.ceil(np.linalg.norm(d) / (speed * scene.robot.dt)))
            traj = scene.start + d * (np.arange(n + 1)[:, None] / n)
            clear = scene.clearance(traj) - scene.robot.rest_radius
            term = "success" if clear.min() > 0 else "collision"
            out.append(summarize(scene, self.name, traj, clear, term, n, scene.robot.dt, 0.0, speed=speed))
        return out


register(StraightLine())
'''


def _open_scene(tmp_path) -> Path:
    scene = Scene("open", [0, 0, 6, 3], [0.6, 1.5], [5.4, 1.5], np.array([[3.0, 0.2, 0.3]]))
    return Path(scene.save(tmp_path / "open.json"))


def _grlsnam(args, tmp_path, plugin="toy_method"):
    (tmp_path / "toy_method.py").write_text(TOY)
    env = {**os.environ, "GRLSNAM_METHODS": plugin,
           "PYTHONPATH": os.pathsep.join([str(tmp_path), str(ROOT), os.environ.get("PYTHONPATH", "")])}
    return subprocess.run([sys.executable, "-m", "grlsnam", *args], capture_output=True, text=True, env=env,
                          cwd=tmp_path, timeout=600)


def test_a_method_of_ones_own_runs_through_eval_and_the_report(tmp_path):
    scene = _open_scene(tmp_path)
    suite = {"format": "grlsnam-suite/1", "name": "toy", "splits": [{"name": "open", "scenes": [str(scene)]}],
             "methods": ["toy-straight", {"name": "toy-fast", "method": "toy-straight", "params": {"speed": 1.0}},
                         "rigid-astar"], "trials": 2}
    (tmp_path / "toy.json").write_text(json.dumps(suite))
    out = _grlsnam(["eval", "--suite", str(tmp_path / "toy.json"), "--out", str(tmp_path / "res"), "--workers", "2"],
                   tmp_path)
    assert out.returncode == 0, out.stderr[-2000:]
    recs = [json.loads(line) for line in (tmp_path / "res" / "episodes.jsonl").read_text().splitlines()]
    by = {}
    for r in recs:
        by.setdefault(r["method"], []).append(r)
    assert sorted(by) == ["rigid-astar", "toy-fast", "toy-straight"] and all(len(v) == 2 for v in by.values())
    assert all(r["error"] is None and r["method_kind"] == "toy-straight" for r in by["toy-fast"] + by["toy-straight"])
    # the params reached the method, the runner's metrics were added to its records
    assert {r["speed"] for r in by["toy-fast"]} == {1.0} and {r["speed"] for r in by["toy-straight"]} == {0.5}
    assert all(r["success"] and r["spl"] is not None for r in by["toy-straight"])
    assert by["toy-fast"][0]["steps"] < by["toy-straight"][0]["steps"]
    rows = {r["method"] for r in csv.DictReader(open(tmp_path / "res" / "summary.csv"))}
    assert {"toy-straight", "toy-fast", "rigid-astar"} <= rows
    report = (tmp_path / "res" / "report.md").read_text()
    assert "| toy-fast |" in report and "| toy-straight |" in report
    # navigate runs it too, and refuses what it does not take
    nav = _grlsnam(["navigate", "--scene", str(scene), "--method", "toy-straight", "--out", str(tmp_path / "nav")],
                   tmp_path)
    assert nav.returncode == 0 and json.loads((tmp_path / "nav" / "episode.json").read_text())["method"] == "toy-straight"
    bad = _grlsnam(["navigate", "--scene", str(scene), "--method", "toy-straight", "--rigid", "--out",
                    str(tmp_path / "nav2")], tmp_path)
    assert bad.returncode == 2 and "--rigid" in bad.stderr and len(bad.stderr.strip().splitlines()) == 1


def test_a_bad_params_object_or_plugin_is_one_line_and_exit_2(tmp_path):
    scene = _open_scene(tmp_path)
    suite = {"format": "grlsnam-suite/1", "name": "toy", "splits": [{"name": "open", "scenes": [str(scene)]}],
             "methods": [{"name": "toy-fast", "method": "toy-straight", "params": {"sped": 1.0}}]}
    (tmp_path / "toy.json").write_text(json.dumps(suite))
    out = _grlsnam(["eval", "--suite", str(tmp_path / "toy.json"), "--out", str(tmp_path / "res")], tmp_path)
    assert out.returncode == 2 and "methods[0].params" in out.stderr and len(out.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "res").exists()
    out = _grlsnam(["eval", "--scenes", str(scene), "--out", str(tmp_path / "res")], tmp_path, plugin="no_such_module")
    assert out.returncode == 2 and "GRLSNAM_METHODS" in out.stderr and len(out.stderr.strip().splitlines()) == 1


def test_the_registry_lists_every_built_in_method_once_in_order():
    names = methods.names()
    assert names[:6] == ("grlsnam", "rigid-astar", "deform-astar", "potential-field", "cbf", "dwa")
    assert names[6:9] == ("potential-field-point", "cbf-point", "dwa-point") and len(names) == 24
    assert [m for m in names if "deep-rl" in methods.get(m).report_sections] == list(names[9:])
    assert [m for m in names if methods.get(m).batched] == ["grlsnam"]
    # the viewers draw a method's robot: the point's margin for every -point variant, deep RL too
    assert [m for m in names if getattr(methods.get(m), "robot", "disc") == "point"] == [
        m for m in names if m.endswith("-point")] and "trpo-dyn-point" in names
    with pytest.raises(GrlsnamInputError, match="registered already"):
        methods.register(type(methods.get("cbf"))("cbf", object, "another cbf"))
    with pytest.raises(GrlsnamInputError, match=r"methods\[0\]\.method"):
        methods.get("rrt", "methods[0].method")


def test_suite_entries_are_checked_against_the_methods_contract():
    """Switches, a meta-policy and params only where the method has them."""
    from eval.suite import _method_entry

    assert _method_entry({"name": "g", "method": "grlsnam", "navigator": {"adapt": False}}, 0)["navigator"] == {"adapt": False}
    for entry, field in [({"name": "c", "method": "cbf", "navigator": {"adapt": False}}, r"methods\[0\]\.navigator\.adapt"),
                         ({"name": "c", "method": "cbf", "meta_policy": "x.pt"}, r"methods\[0\]\.meta_policy"),
                         ({"name": "g", "method": "grlsnam", "params": {"k": 1}}, r"methods\[0\]\.params"),
                         ({"name": "c", "method": "cbf", "params": {"gama": 1.0}}, r"methods\[0\]\.params\.gama"),
                         ({"name": "c", "method": "cbf", "params": {"gamma": "big"}}, r"methods\[0\]\.params\.gamma")]:
        with pytest.raises(GrlsnamInputError, match=field):
            _method_entry(entry, 0)
    assert _method_entry({"name": "c", "method": "cbf", "params": {"gamma": 2.0}}, 0)["params"] == {"gamma": 2.0}
