"""``grlsnam gradcheck`` as a researcher reads it: a legend defining the columns, grad_norm in the
table, a summary line, --dtype float32|float64|both and --steps N (issue 32)."""

import json
import re
import subprocess
import sys

import pytest


def run(*args):
    return subprocess.run([sys.executable, "-m", "grlsnam", "gradcheck", *args], capture_output=True, text=True)


def test_default_run_prints_legend_table_and_summary():
    r = run()
    assert r.returncode == 0, r.stdout + r.stderr
    lines = r.stdout.strip().splitlines()
    for column in ("rel. error =", "inputs     =", "grad_norm  =", "tolerance  ="):
        assert any(line.startswith(column) for line in lines), column   # every column defined
    header = next(line for line in lines if line.startswith("check "))
    assert header.split()[1:] == ["dtype", "rel.", "error", "tolerance", "inputs", "grad_norm", "result"]
    rows = lines[lines.index(header) + 1:-1]
    assert len(rows) == 16 and all(row.split()[-1] == "ok" for row in rows)
    assert all(" float64 " in row for row in rows)   # the default checks the float64 tape, as before
    grad_norms = [float(row.split()[-2]) for row in rows]
    assert all(g > 0 for g in grad_norms)
    m = re.fullmatch(r"16 of 16 checks passed; worst rel\. error (\S+) in float64 \((.+), tolerance (\S+)\)", lines[-1])
    assert m, lines[-1]
    worst = max(float(row.split()[-5]) for row in rows)
    assert float(m.group(1)) == pytest.approx(worst, rel=0.01)
    assert "rollout loss, T=6" in r.stdout


def test_float32_longer_rollout_as_json():
    r = run("--dtype", "float32", "--steps", "3", "--json")
    assert r.returncode == 0, r.stdout + r.stderr
    rows = json.loads(r.stdout)
    assert len(rows) == 16 and {row["dtype"] for row in rows} == {"float32"}
    assert all(row["passed"] and row["grad_norm"] > 0 for row in rows)
    roll = [row for row in rows if row["name"].startswith("rollout")]
    assert [row["name"] for row in roll] == ["rollout loss, T=3"] and roll[0]["tolerance"] == 1e-4
    assert max(row["rel_error"] for row in rows) > 1e-9   # the float32 tape, not the float64 one again


def test_both_dtypes_summarised_in_one_line():
    r = run("--dtype", "both", "--steps", "1")
    assert r.returncode == 0, r.stdout + r.stderr
    last = r.stdout.strip().splitlines()[-1]
    assert last.startswith("32 of 32 checks passed; worst rel. error ")
    assert " in float64 (" in last and " in float32 (" in last


@pytest.mark.parametrize("args, field", [(["--steps", "0"], "--steps"), (["--steps", "100000"], "--steps")])
def test_bad_options_give_one_line_and_exit_2(args, field):
    r = run(*args)
    assert r.returncode == 2 and r.stdout == ""
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"grlsnam: error: {field}:"), r.stderr
