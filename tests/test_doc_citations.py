"""Every Markdown file that a docstring or comment of the project's Python code cites exists
(issue 32: three modules cited a design file that is not in the repository).

A citation is a name ending in ``.md`` in a docstring or comment; it must be a file of the
repository (a bare name: at the root or in docs/), or a file the code writes (``report.md``)."""

import ast
import io
import re
import tokenize
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
PACKAGES = ("grlsnam", "warp_kernels", "training", "eval", "tests")
CITED = re.compile(r"(?<![\w/.:-])((?:[\w-]+/)*[\w.-]*\w\.md)\b")


def _python_files():
    for pkg in PACKAGES:
        yield from sorted((ROOT / pkg).rglob("*.py"))


def _docstrings_and_comments(source: str):
    """(line, text) of every docstring (module, class, function) and every comment."""
    tree = ast.parse(source)
    for node in ast.walk(tree):
        if isinstance(node, (ast.Module, ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef)):
            doc = ast.get_docstring(node, clean=False)
            if doc is not None:
                yield node.body[0].lineno, doc
    for tok in tokenize.generate_tokens(io.StringIO(source).readline):
        if tok.type == tokenize.COMMENT:
            yield tok.start[0], tok.string


def _written_names() -> set:
    """Markdown files the code itself writes (``report.md``, ``sweep.md``, ...): the names in its
    one-word string constants, so a docstring naming an output is no citation of a doc."""
    names = set()
    for path in _python_files():
        if path.relative_to(ROOT).parts[0] == "tests":   # the code writes them; tests only read them
            continue
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Constant) and isinstance(node.value, str) and not re.search(r"\s", node.value):
                names.update(Path(m).name for m in CITED.findall(node.value))
    return names


def _exists(cited: str) -> bool:
    return (ROOT / cited).is_file() or (ROOT / "docs" / cited).is_file()


def missing_citations() -> list:
    written = _written_names()
    bad = []
    for path in _python_files():
        rel = path.relative_to(ROOT).as_posix()
        for line, text in _docstrings_and_comments(path.read_text()):
            for cited in CITED.findall(text):
                output = Path(cited).name in written and not cited.startswith("docs/")   # OUT/sweep.md
                if not (_exists(cited) or output):
                    bad.append(f"{rel}:{line}: {cited}")
    return bad


def test_no_docstring_or_comment_cites_a_missing_markdown_file():
    assert missing_citations() == []


def test_the_citation_check_finds_a_missing_file():
    """The scan is not vacuous: it sees docstrings and comments, and a missing doc fails it."""
    src = '"""See docs/physics.md and docs/NOPE.md."""\nx = 1  # as DESIGN.md says\n'
    cited = [c for _, t in _docstrings_and_comments(src) for c in CITED.findall(t)]
    assert cited == ["docs/physics.md", "docs/NOPE.md", "DESIGN.md"]
    assert [_exists(c) for c in cited] == [True, False, False]
    written = _written_names()
    assert {"report.md", "sweep.md"} <= written and not {"DESIGN.md", "NOPE.md"} & written
    assert "http://x.org/a.md" not in CITED.findall("http://x.org/a.md")
