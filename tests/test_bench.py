"""The kernel benchmark runs and reports every field (no timing assertions: machines are noisy)."""

import json

import pytest

from eval.bench import kernels as bench_kernels


def test_bench_reports_fields(tmp_path):
    out = tmp_path / "k.json"
    rows = bench_kernels.run(batches=(2,), out=str(out), repeats=1)
    data = json.loads(out.read_text())
    assert data["rows"] == rows and data["meta"]["horizon"] == 6
    row = rows[0]
    for key in ("warp_step_s", "warp_step_recorded_s", "torch_step_s", "warp_rollout_fwd_bwd_s",
                "torch_rollout_fwd_bwd_s", "warp_backward_over_forward"):
        assert row[key] > 0, key


def test_navigator_bench_reports_split(tmp_path):
    from eval.bench import navigator as bench_navigator

    rows = bench_navigator.run(batches=(1, 2), steps=20, out=str(tmp_path / "n.json"), repeats=2)
    assert [r["batch"] for r in rows] == [1, 2] and all(r["env_steps_per_s"] > 0 for r in rows)
    assert all(len(r["runs"]) == 2 and r["env_steps_per_s"] == max(r["runs"]) for r in rows)  # best of the turns
    cost = bench_navigator.step_cost(rows[0], rows[1])
    t = [r["batch"] / r["env_steps_per_s"] for r in rows]  # F + B m reproduces both step times
    assert cost["fixed_s"] + cost["per_robot_s"] == pytest.approx(t[0]) and \
        cost["fixed_s"] + 2 * cost["per_robot_s"] == pytest.approx(t[1])
    assert set(rows[0]["time_fraction"]) == {"sensing", "stages", "policies", "physics", "adaptation", "bookkeeping"}
    assert 0.5 < sum(rows[0]["time_fraction"].values()) <= 1.01
    # a first plan per robot, then re-plans only at the every-T_f checks (and stage starts)
    T_f = bench_navigator.NavigatorConfig().T_f
    assert all(1 / 20 <= r["plans_per_step"] <= 1 / 20 + 1 / T_f + 1e-9 for r in rows)


def test_env_bench_compares_batched_with_sb3_vec_envs(tmp_path, capsys):
    from eval.bench import env as bench_env

    rows = bench_env.run(controls=("kin",), envs=(2,), steps=5, repeats=1, out=str(tmp_path / "e.json"),
                         kinds=("batched", "dummy"))
    assert sorted(r["kind"] for r in rows) == ["batched", "dummy"]
    assert all(r["n_envs"] == 2 and r["env_steps_per_s"] > 0 for r in rows)
    assert json.loads((tmp_path / "e.json").read_text())["rows"] == rows
    assert "| kin | 2 |" in capsys.readouterr().out
