"""The documented numbers' registry (docs/numbers.json) and its check (python -m eval.studies.check_numbers):
each entry's text is what its doc prints, and the check tells a rerun inside its interval from one
outside."""

import json

import numpy as np
import pytest

from eval.studies import check_numbers as cn
from eval.intervals import bootstrap_mean, wilson


def test_every_documented_number_is_printed_in_its_doc_as_registered():
    reg = cn.load_registry()
    assert len(reg["numbers"]) >= 20
    for e in reg["numbers"]:
        doc = (cn.ROOT / e["doc"]).read_text()
        assert e["text"] == cn.entry_text(e["value"], e["interval"], e["digits"]), e["id"]
        assert e["text"] in doc, (e["id"], e["doc"])
    ids = [e["id"] for e in reg["numbers"]]
    assert len(ids) == len(set(ids))
    for name, s in reg["suites"].items():
        assert s["command"].startswith("grlsnam eval --suite "), name


def _records(successes, n, spl, method="grlsnam", split="test-id"):
    return [{"method": method, "split": split, "perturbation": "nominal", "success": i < successes,
             "spl": spl[i] if i < successes else 0.0, "error": None} for i in range(n)]


def test_intervals_are_wilson_and_bootstrap():
    lo, hi = wilson(14, 15)
    assert lo == pytest.approx(0.7018, abs=1e-4) and hi == pytest.approx(0.9881, abs=1e-4)   # the Wilson formula
    assert wilson(0, 10)[0] == 0.0 and wilson(10, 10)[1] == 1.0
    v = np.random.default_rng(0).normal(1.0, 0.2, 200)
    lo, hi = bootstrap_mean(v)
    half = 1.96 * v.std(ddof=1) / np.sqrt(len(v))
    assert lo < v.mean() < hi and abs((hi - lo) / 2 - half) < 0.2 * half
    assert bootstrap_mean(v) == bootstrap_mean(v)   # a fixed seed: the same report every time


def test_check_tells_a_rerun_inside_from_one_outside():
    spl = list(np.linspace(0.8, 1.0, 30))
    value, interval = cn.measure(_records(28, 30, spl), "all", "grlsnam", None, "success_rate")
    entry = {"id": "x", "suite": "s", "split": "all", "method": "grlsnam", "perturbation": None,
             "metric": "success_rate", "value": round(value, 2), "interval": [round(interval[0], 2), round(interval[1], 2)],
             "digits": 2, "text": cn.entry_text(round(value, 2), interval, 2)}
    inside = cn.check([entry], {"s": _records(27, 30, spl)})        # one more failure: still inside
    outside = cn.check([entry], {"s": _records(15, 30, spl)})       # half of them: far outside
    assert inside[0]["inside"] and not outside[0]["inside"]
    # a mean: SPL over the successful runs
    v, iv = cn.measure(_records(30, 30, spl), "test-id", "grlsnam", None, "spl")
    assert v == pytest.approx(np.mean(spl)) and iv[0] < v < iv[1]
    entry.update(metric="spl", value=v, interval=list(iv))
    assert cn.check([entry], {"s": _records(30, 30, spl)})[0]["inside"]
    assert not cn.check([entry], {"s": _records(30, 30, [0.5] * 30)})[0]["inside"]


def test_the_command_reads_given_results_and_exits_1_on_a_number_outside(tmp_path, capsys):
    folder = tmp_path / "run"
    folder.mkdir()
    (folder / "episodes.jsonl").write_text("\n".join(json.dumps(r) for r in _records(10, 30, [0.9] * 30)) + "\n")
    reg = {"format": cn.FORMAT, "suites": {"s": {"command": "grlsnam eval --suite s", "quick": True}},
           "numbers": [{"id": "n1", "doc": "README.md", "text": "1.00 [0.89, 1.00]", "suite": "s", "method": "grlsnam",
                        "split": "all", "perturbation": None, "metric": "success_rate", "value": 1.0,
                        "interval": [0.89, 1.0], "digits": 2}]}
    path = tmp_path / "numbers.json"
    path.write_text(json.dumps(reg))
    assert cn.main(["--registry", str(path), "--results", f"s={folder}"]) == 1
    assert "OUTSIDE" in capsys.readouterr().out
    assert cn.main(["--registry", str(path), "--results", f"t={folder}"]) == 2      # no such suite
    reg["format"] = "grlsnam-numbers/0"
    path.write_text(json.dumps(reg))
    assert cn.main(["--registry", str(path), "--list"]) == 2
    assert "format" in capsys.readouterr().err


def test_rebaseline_rewrites_each_entry_and_its_doc_and_refuses_an_ambiguous_text(tmp_path):
    doc = tmp_path / "doc.md"
    doc.write_text("| A | 1.00 [0.89, 1.00] |\n| B | 1.00 [0.89, 1.00] |\nrate C 0.50 [0.33, 0.67]; again 0.50 [0.33, 0.67].\n")
    e = lambda i, text, v, iv, m: {"id": i, "doc": "doc.md", "text": text, "suite": "s", "method": m, "split": "all",
                                   "perturbation": None, "metric": "success_rate", "value": v, "interval": iv,
                                   "digits": 2}
    reg = {"format": cn.FORMAT, "suites": {"s": {"command": "grlsnam eval --suite s", "quick": True}},
           "numbers": [e("a", "1.00 [0.89, 1.00]", 1.0, [0.89, 1.0], "grlsnam"),
                       e("b", "1.00 [0.89, 1.00]", 1.0, [0.89, 1.0], "cbf"),
                       e("c", "0.50 [0.33, 0.67]", 0.5, [0.33, 0.67], "dwa")]}
    recs = (_records(15, 30, [0.9] * 30) + _records(3, 30, [0.9] * 30, method="cbf")
            + _records(30, 30, [0.9] * 30, method="dwa"))
    problems = cn.rebaseline(reg, reg["numbers"], {"s": recs}, root=tmp_path)
    a, b, c = reg["numbers"]
    # a and b share a text printed once each: given in registry order (a's new text is c's old one,
    # and it is not edited again)
    assert a["value"] == 0.5 and b["value"] == 0.1
    lines = doc.read_text().splitlines()
    assert lines[0] == f"| A | {a['text']} |" and lines[1] == f"| B | {b['text']} |"
    # c's text is printed twice for one entry (prose quoting it): not placed, left as it was
    assert c["value"] == 0.5 and len(problems) == 1 and problems[0][0] == ["c"]
    assert "'0.50 [0.33, 0.67]' is printed 2 times" in problems[0][1]
    assert lines[2] == "rate C 0.50 [0.33, 0.67]; again 0.50 [0.33, 0.67]."
