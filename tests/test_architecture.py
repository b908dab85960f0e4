"""The layering of docs/architecture.md, checked on every import statement (function-level ones
included): every unit (a subpackage, or a top-level module of grlsnam) sits in one layer of
``LAYERS``, lowest first, and imports only from its own layer or lower ones; the units of one
layer do not import each other at all, so the import graph between units has no circle."""

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
PACKAGES = ("warp_kernels", "grlsnam", "training", "eval")
# lowest first; a unit is a subpackage (grlsnam.world, eval.bench) or a top-level module (grlsnam.errors)
LAYERS = (
    ("warp_kernels",),
    ("grlsnam", "grlsnam.errors"),                    # the package itself holds only __version__
    ("grlsnam.jsonio", "grlsnam.invocation", "grlsnam.distributed", "grlsnam.robot", "grlsnam.intervals"),
    ("grlsnam.coefficients", "grlsnam.device"),
    ("grlsnam.physics",),
    ("grlsnam.world",),
    ("grlsnam.navigation",),
    ("grlsnam.learning", "grlsnam.viz"),
    ("grlsnam.envs",),
    ("grlsnam.baselines",),
    ("grlsnam.methods",),
    ("grlsnam.demo",),
    ("training",),
    ("training.rl",),
    ("eval",),                                        # the harness: suite, runner, report, figures
    ("eval.bench", "eval.studies"),
    ("grlsnam.cli",),                                 # the command line dispatches to every part
    ("grlsnam.__main__",),
)
LAYER = {unit: i for i, layer in enumerate(LAYERS) for unit in layer}
SUBPACKAGES = {"grlsnam": None, "eval": ("bench", "studies"), "training": ("rl",)}   # None: every subpackage


def unit_of(module: str) -> str:
    """The layering unit of a dotted module name."""
    parts = module.split(".")
    if parts[0] not in SUBPACKAGES or len(parts) == 1:
        return parts[0]
    subs = SUBPACKAGES[parts[0]]
    if subs is None or parts[1] in subs:
        return ".".join(parts[:2])
    return parts[0]


def _module_name(path: Path, root: Path = ROOT) -> str:
    parts = list(path.relative_to(root).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _imports(path: Path, package: str, root: Path = ROOT):
    """(line, dotted module) of every import in ``path`` (relative ones resolved; one that climbs
    out of the project yields "?")."""
    tree = ast.parse(path.read_text(), filename=str(path))
    here = _module_name(path, root).split(".")
    if path.name != "__init__.py":
        here = here[:-1]
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for alias in node.names:
                yield node.lineno, alias.name
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                if node.level - 1 >= len(here):
                    yield node.lineno, "?"
                    continue
                base = here[: len(here) - (node.level - 1)]
            else:
                base = []
            module = ".".join(base + ([node.module] if node.module else []))
            if node.module:
                yield node.lineno, module
            for alias in node.names:   # "from grlsnam import methods" imports the module grlsnam.methods
                sub = root.joinpath(*module.split("."), alias.name)
                if sub.with_suffix(".py").is_file() or sub.is_dir():
                    yield node.lineno, f"{module}.{alias.name}"


def project_edges(root: Path = ROOT):
    """(file, line, from unit, to unit) of every import between two different project units."""
    for package in PACKAGES:
        for path in sorted((root / package).rglob("*.py")):
            src = unit_of(_module_name(path, root))
            for line, module in _imports(path, package, root):
                top = module.split(".")[0]
                if top == "?" or top in PACKAGES:
                    dst = "?" if top == "?" else unit_of(module)
                    if dst != src:
                        yield path.relative_to(root).as_posix(), line, src, dst


def test_every_unit_has_a_layer():
    units = {unit_of(_module_name(p)) for package in PACKAGES for p in (ROOT / package).rglob("*.py")}
    assert sorted(units - set(LAYER)) == []
    assert sorted(set(LAYER) - units) == []   # no layer names a unit that is gone


def test_imports_flow_down_the_layers():
    """No back arrow (an import of a higher layer) and no import between units of one layer."""
    bad = [f"{f}:{line} {src} imports {dst}" for f, line, src, dst in project_edges()
           if dst == "?" or LAYER[dst] >= LAYER[src]]
    assert bad == []


def test_the_checker_sees_function_level_and_relative_imports(tmp_path):
    """The checker itself: an upward import inside a function, a relative import that climbs out
    of the project, and a unit of one layer importing another of the same layer are all reported."""
    for d in ("grlsnam/sub", "grlsnam/viz", "grlsnam/learning", "eval"):
        (tmp_path / d).mkdir(parents=True, exist_ok=True)
    probe = tmp_path / "grlsnam" / "sub" / "probe.py"
    probe.write_text("from .. import scene\nfrom ... import eval\ndef f():\n    from eval import suite\n")
    (tmp_path / "grlsnam" / "scene.py").write_text("")
    assert list(_imports(probe, "grlsnam", tmp_path)) == [(1, "grlsnam.scene"), (2, "?"), (4, "eval")]
    (tmp_path / "grlsnam" / "viz" / "draw.py").write_text("def f():\n    from ..learning import net\n")
    (tmp_path / "grlsnam" / "learning" / "net.py").write_text("from ..viz import draw\n")
    (tmp_path / "grlsnam" / "errors.py").write_text("def f():\n    from grlsnam.world import scene\n")
    edges = {(src, dst) for _, _, src, dst in project_edges(tmp_path)}
    assert {("grlsnam.viz", "grlsnam.learning"), ("grlsnam.learning", "grlsnam.viz"),
            ("grlsnam.errors", "grlsnam.world"), ("grlsnam.sub", "?")} <= edges
    bad = [(s, d) for s, d in edges if d == "?" or LAYER.get(d, 99) >= LAYER.get(s, -1)]
    assert ("grlsnam.viz", "grlsnam.learning") in bad and ("grlsnam.learning", "grlsnam.viz") in bad
    assert ("grlsnam.errors", "grlsnam.world") in bad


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


def _doc_block(marker: str) -> str:
    """The fenced block after the ``<!-- marker...`` comment of docs/architecture.md."""
    doc = (ROOT / "docs" / "architecture.md").read_text()
    after = doc[doc.index(f"<!-- {marker}"):]
    return after.split("```", 2)[1]


def test_the_architecture_doc_lists_the_layers_the_test_checks():
    rows = [tuple(u.strip() for u in line.split(",")) for line in _doc_block("layers").strip().splitlines()]
    assert tuple(rows) == LAYERS


def test_the_architecture_doc_names_every_module():
    """Each module file of grlsnam/, training/ and eval/ is named in the doc's tree, under its own
    folder's line or the lines that follow it (a stale or missing entry fails)."""
    import re

    tree = _doc_block("modules")
    missing = []
    for package in ("grlsnam", "training", "eval"):
        for path in sorted((ROOT / package).rglob("*.py")):
            rel = path.relative_to(ROOT)
            if rel.name == "__init__.py" and rel.parent.as_posix() not in ("grlsnam/cli",):
                continue
            if not re.search(rf"(?<![\w/]){re.escape(rel.name)}", tree):
                missing.append(rel.as_posix())
    assert missing == []
    named = set(re.findall(r"([a-z_]+)/", tree))
    folders = {p.name for p in ROOT.glob("*/") if p.is_dir()} | {p.name for pkg in ("grlsnam", "eval", "training")
                                                                 for p in (ROOT / pkg).iterdir() if p.is_dir()}
    assert named <= folders, sorted(named - folders)


def test_every_package_is_installed():
    """pyproject.toml lists every folder of the project that holds Python modules (a package left
    out works in an editable install and is missing from a wheel)."""
    import tomllib

    listed = set(tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]["packages"])
    found = {p.parent.relative_to(ROOT).as_posix().replace("/", ".")
             for package in PACKAGES for p in (ROOT / package).rglob("*.py")}
    assert sorted(found - listed) == []
