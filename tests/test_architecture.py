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
