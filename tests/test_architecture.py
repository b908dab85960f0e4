"""The import direction of docs/architecture.md, checked on every import statement (function-level
ones included): warp_kernels <- grlsnam <- training <- eval; only grlsnam/cli.py reaches up."""

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
PACKAGES = ("warp_kernels", "grlsnam", "training", "eval")
# what each package may import from the project (besides itself)
ALLOWED = {"warp_kernels": set(), "grlsnam": {"warp_kernels"}, "training": {"warp_kernels", "grlsnam"},
           "eval": {"warp_kernels", "grlsnam", "training"}}
EXCEPTIONS = {"grlsnam/cli.py": {"training", "eval"}}  # the command line dispatches to every part


def _imports(path: Path, package: str, root: Path = ROOT):
    tree = ast.parse(path.read_text(), filename=str(path))
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for alias in node.names:
                yield node.lineno, alias.name.split(".")[0]
        elif isinstance(node, ast.ImportFrom):
            if node.level:  # relative: stays inside its own package unless it climbs out of it
                depth = len(path.relative_to(root / package).parts) - 1
                yield node.lineno, package if node.level <= depth + 1 else "?"
            elif node.module:
                yield node.lineno, node.module.split(".")[0]


def test_imports_flow_one_way():
    bad = []
    for package in PACKAGES:
        for path in sorted((ROOT / package).rglob("*.py")):
            rel = path.relative_to(ROOT).as_posix()
            allowed = ALLOWED[package] | {package} | EXCEPTIONS.get(rel, set())
            for line, top in _imports(path, package):
                if (top in PACKAGES or top == "?") and top not in allowed:
                    bad.append(f"{rel}:{line} imports {top}")
    assert bad == []


def test_the_checker_sees_function_level_and_relative_imports(tmp_path):
    """The checker itself: an upward import inside a function, and a relative import that climbs
    out of its package, are both reported."""
    (tmp_path / "grlsnam" / "sub").mkdir(parents=True)
    probe = tmp_path / "grlsnam" / "sub" / "probe.py"
    probe.write_text("from .. import scene\nfrom ... import eval\ndef f():\n    from eval import suite\n")
    assert list(_imports(probe, "grlsnam", tmp_path)) == [(1, "grlsnam"), (2, "?"), (4, "eval")]


def test_scene_data_does_not_start_the_physics_engine():
    """Scenes, generators, families and dungeon maps need only the robot's parameters
    (grlsnam.robot): importing them loads neither Warp nor the kernels."""
    import subprocess
    import sys
    code = ("import sys, grlsnam.world.scene, grlsnam.world.generators, grlsnam.world.families, grlsnam.world.dungeon, grlsnam.robot; "
            "bad = sorted(m for m in sys.modules if m.split('.')[0] in ('warp', 'warp_kernels', 'torch') "
            "or m == 'grlsnam.physics'); print(bad); sys.exit(1 if bad else 0)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT)
    assert out.returncode == 0, out.stdout + out.stderr


def test_the_state_has_one_list_of_names():
    """The physics state, the torch bridge's inputs and the dataset's windows share one order."""
    from grlsnam.physics import bridge
    from grlsnam import physics, robot
    from training import dataset
    assert physics.STATE_FIELDS is robot.STATE_FIELDS and bridge.STATE_INPUTS is robot.STATE_FIELDS
    assert dataset.STATE_INPUTS is robot.STATE_FIELDS
    assert physics.RingParams is robot.RingParams


def test_every_process_pool_kills_its_workers_with_the_parent():
    """Every ProcessPoolExecutor of the project starts its workers with
    grlsnam.distributed.pool_worker_init (a worker exits when its parent dies): Table 5's pool
    lacked it, and the workers of a killed run trained on as orphans for half an hour."""
    found = []
    for package in PACKAGES:
        for path in sorted((ROOT / package).rglob("*.py")):
            for node in ast.walk(ast.parse(path.read_text(), filename=str(path))):
                if isinstance(node, ast.Call) and getattr(node.func, "id", getattr(node.func, "attr", "")) == "ProcessPoolExecutor":
                    init = {k.arg: k.value for k in node.keywords}.get("initializer")
                    found.append((path.relative_to(ROOT).as_posix(), getattr(init, "id", None)))
    assert len(found) >= 3 and all(init == "pool_worker_init" for _, init in found), found


def test_moved_modules_keep_their_old_import_paths():
    """grlsnam.<old> is the very module at its new home (not a copy: one set of globals), and no
    file is left at an old path."""
    import importlib

    from grlsnam._moved import MOVED

    for old, new in MOVED.items():
        assert not (ROOT / "grlsnam" / f"{old}.py").exists(), old
        a = importlib.import_module(f"grlsnam.{old}")
        b = importlib.import_module(f"grlsnam.{new}")
        assert a is b and a.__spec__.name == f"grlsnam.{new}", old
    from grlsnam.navigator import NavigatorConfig
    from grlsnam.navigation.navigator import NavigatorConfig as New
    assert NavigatorConfig is New


def test_the_project_imports_moved_modules_by_their_new_paths():
    """The aliases are for users: the project's own imports name the new homes."""
    from grlsnam._moved import MOVED

    bad = []
    for package in PACKAGES + ("tests",):
        for path in sorted((ROOT / package).rglob("*.py")):
            rel = path.relative_to(ROOT).as_posix()
            if rel in ("grlsnam/_moved.py", "tests/test_architecture.py"):
                continue
            for node in ast.walk(ast.parse(path.read_text())):
                if isinstance(node, ast.ImportFrom) and not node.level and node.module:
                    parts = node.module.split(".")
                    if parts[0] == "grlsnam" and len(parts) > 1 and parts[1] in MOVED:
                        bad.append(f"{rel}:{node.lineno} from {node.module}")
                    if node.module == "grlsnam":
                        bad += [f"{rel}:{node.lineno} from grlsnam import {a.name}" for a in node.names if a.name in MOVED]
                elif isinstance(node, ast.Import):
                    bad += [f"{rel}:{node.lineno} import {a.name}" for a in node.names
                            if a.name.split(".")[0] == "grlsnam" and len(a.name.split(".")) > 1
                            and a.name.split(".")[1] in MOVED]
                elif isinstance(node, ast.ImportFrom) and node.level and package == "grlsnam":
                    # the package the relative import starts from, as a dotted path under ROOT
                    here = list(path.relative_to(ROOT).parent.parts)
                    base = here[: len(here) - (node.level - 1)]
                    target = base + (node.module.split(".") if node.module else [])
                    if target[:1] == ["grlsnam"] and len(target) > 1 and target[1] in MOVED:
                        bad.append(f"{rel}:{node.lineno} from {'.' * node.level}{node.module}")
                    if target == ["grlsnam"]:
                        bad += [f"{rel}:{node.lineno} from {'.' * node.level} import {a.name}"
                                for a in node.names if a.name in MOVED]
    assert bad == []
