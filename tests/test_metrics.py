"""Metrics on hand-made trajectories with known answers."""

import math

import numpy as np
import pytest

from grlsnam.navigation.episode import summarize
from grlsnam.navigation.metrics import heading_change_per_metre
from grlsnam.navigation.metrics import detour, normalised_auc, ompl_smoothness, paper_mapping_ratio, paper_metrics, spl, steps_to_threshold
from grlsnam.world.scene import Scene


def test_spl_and_detour():
    assert spl(True, 4.0, 5.0) == pytest.approx(0.8)
    assert spl(True, 4.0, 3.5) == pytest.approx(1.0)  # max(l, p) in the denominator
    assert spl(False, 4.0, 4.0) == 0.0 and spl(True, None, 4.0) == 0.0
    assert detour(True, 4.0, 5.0) == pytest.approx(1.25) and detour(False, 4.0, 5.0) is None


def test_smoothness_known_answers():
    straight = np.column_stack([np.linspace(0, 3, 31), np.zeros(31)])
    assert ompl_smoothness(straight) == pytest.approx(0.0, abs=1e-12) and heading_change_per_metre(straight) == pytest.approx(0.0, abs=1e-12)
    corner = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0]])  # one right angle, a = b = 1
    assert ompl_smoothness(corner) == pytest.approx((2 * (math.pi / 2) / 2) ** 2)
    assert heading_change_per_metre(corner) == pytest.approx((math.pi / 2) / 2.0)
    circle = np.stack([np.cos(np.linspace(0, 2 * np.pi, 721)), np.sin(np.linspace(0, 2 * np.pi, 721))], 1)
    assert heading_change_per_metre(circle) == pytest.approx(1.0, rel=2e-3)  # curvature of a unit circle (one turn lost at the ends)


def test_sample_efficiency():
    steps = [0, 100, 200, 300, 400]
    succ = [0.0, 0.5, 0.8, 0.9, 1.0]
    assert normalised_auc(steps, succ) == pytest.approx((0.25 + 0.65 + 0.85 + 0.95) / 4)
    assert steps_to_threshold(steps, succ, 0.8) == 200 and steps_to_threshold(steps, succ, 1.1) is None


def test_episode_record_counts_collisions_and_clearance():
    scene = Scene("s", [0, 0, 4, 2], [0.5, 1.0], [3.5, 1.0], np.zeros((0, 3)))
    traj = np.column_stack([np.linspace(0.5, 3.5, 11), np.ones(11)])
    ep = summarize(scene, "m", traj, [0.3, 0.2, -0.01, 0.1], "collision", 4, 0.03, 0.4)
    assert ep["collisions"] == 1 and ep["min_clearance"] == pytest.approx(-0.01)
    assert ep["path_length"] == pytest.approx(3.0) and ep["spl_straight"] == 0.0
    ok = summarize(scene, "m", traj, [0.3], "success", 10, 0.03, 0.4)
    assert ok["spl_straight"] == pytest.approx(1.0)
    # wrapped round an obstacle: every boundary sample outside, yet a collision; the fields agree
    wrapped = summarize(scene, "m", traj, [0.3, 0.05, 0.02], "collision", 3, 0.03, 0.4)
    assert wrapped["collisions"] == 1 and wrapped["min_clearance"] == 0.0
    assert ok["collisions"] == 0 and ok["min_clearance"] == pytest.approx(0.3)
    with pytest.raises(ValueError):
        summarize(scene, "m", traj, [], "exploded", 1, 0.03, 0.0)
    # through contact (Table 6 the paper's way): steps in contact and contact onsets
    kept = summarize(scene, "m", traj, [0.1, -0.01, -0.02, 0.05, -0.01], "timeout", 5, 0.03, 0.4)
    assert kept["collisions"] == 3 and kept["contact_events"] == 2
    assert ok["contact_events"] == 0 and ep["contact_events"] == 1 and wrapped["contact_events"] == 1
    # a ring wrapped round an obstacle while the run goes on: every sample outside, yet in contact
    around = summarize(scene, "m", traj, [0.3, 0.05, 0.02, 0.1, 0.04], "timeout", 5, 0.03, 0.4,
                       contact=[0, 1, 1, 0, 1])
    assert around["collisions"] == 3 and around["contact_events"] == 2 and around["min_clearance"] == 0.0


def test_paper_definitions_known_answers():
    """The authors' definitions: success within 0.30 m (ours needs 0.05 m), quality up to that
    point, centre-to-surface clearance, and a 0.1 m lattice over the obstacles' extent + 2 m."""
    scene = Scene("p", [-5, -5, 5, 5], [-3.0, 2.0], [3.0, 2.0], np.array([[0.0, 0.0, 1.0]]))
    # workspace [-3, 3]^2 (36 m^2); a single centre position maps a 1 m disc: pi / 36
    assert paper_mapping_ratio(scene, [[0.0, 0.0]]) == pytest.approx(np.pi / 36, rel=0.02)
    # the centre passes 1 m above the circle's top (clearance 1.0) and stops 0.25 m short
    traj = np.column_stack([np.linspace(-3.0, 2.75, 116), np.full(116, 2.0)])
    ep = {"trajectory": traj.tolist()}
    m = paper_metrics(ep, scene)
    assert m["paper_success"] and m["paper_min_clearance"] == pytest.approx(1.0)
    first = np.nonzero(np.linalg.norm(traj - scene.goal, axis=1) <= 0.30)[0][0]
    assert m["paper_spl"] == pytest.approx(6.0 / max(6.0, traj[first, 0] + 3.0))
    assert m["paper_detour"] == pytest.approx((traj[first, 0] + 3.0) / 6.0)
    short = paper_metrics({"trajectory": traj[:60].tolist()}, scene)
    assert not short["paper_success"] and short["paper_spl"] == 0.0 and short["paper_detour"] is None
    assert short["paper_mapping_ratio"] < m["paper_mapping_ratio"]


def test_registry_populations_known_answer():
    """Each registered metric is averaged over its population: success-only quality, all-run rates,
    the wall time over every record (errors included), the authors' quality over their successes;
    and summary.csv's columns are the registry's, in its order."""
    from eval.report import aggregate, columns
    from grlsnam.navigation.metrics import SUMMARY_METRICS
    base = dict(method="m", split="s", collisions=0, contact_events=0, mean_clearance=0.2, mapping_ratio=0.5,
                smoothness=1.0, ompl_smoothness=1.0, spl_straight=0.5, detour=1.2, steps=100)
    recs = [dict(base, success=True, spl=0.8, min_clearance=0.10, wall_s=1.0, paper_success=True, paper_spl=0.6,
                 paper_detour=1.5, paper_min_clearance=0.3, paper_mapping_ratio=0.2),
            dict(base, success=True, spl=0.6, min_clearance=0.30, wall_s=3.0, paper_success=False, paper_spl=0.0,
                 paper_detour=None, paper_min_clearance=0.1, paper_mapping_ratio=0.4),
            dict(base, success=False, spl=0.0, min_clearance=-0.01, collisions=1, contact_events=1, wall_s=5.0),
            {"method": "m", "split": "s", "error": "boom", "wall_s": 7.0}]
    row = aggregate(recs, "s", "m")
    assert (row["episodes"], row["successes"], row["errors"]) == (4, 2, 1)
    assert row["success_rate"] == pytest.approx(2 / 3) and row["spl_all"] == pytest.approx(1.4 / 3)
    assert row["spl"] == pytest.approx(0.7) and row["min_clearance"] == pytest.approx(0.2)
    assert row["collisions"] == pytest.approx(1 / 3) and row["wall_s"] == pytest.approx(4.0)
    assert row["mapping_pct"] == pytest.approx(50.0)
    assert row["paper_success_rate"] == pytest.approx(0.5) and row["paper_spl"] == pytest.approx(0.6)
    assert row["paper_mapping_pct"] == pytest.approx(20.0) and row["paper_min_clearance"] == pytest.approx(0.3)
    assert columns()[6:] == tuple(m.column for m in SUMMARY_METRICS)


def test_a_metric_added_to_the_registry_reaches_summary_csv_and_table1(tmp_path, monkeypatch):
    """Adding a metric is one registry entry: summary.csv gets its column, the report's Table 1
    its column at the entry's position and "who wins where" its line, with nothing else edited."""
    import csv

    from eval.report import write_tables
    from grlsnam.navigation import metrics

    extra = metrics.Metric("path_m", "path_length", "success", label="path (m) ↓", digits=1, table1=5,
                           better="min", wins="path length")
    monkeypatch.setattr(metrics, "SUMMARY_METRICS", metrics.SUMMARY_METRICS + (extra,))
    base = dict(method="m", split="s", perturbation="nominal", error=None)
    recs = [dict(base, success=True, spl=0.8, path_length=4.0, min_clearance=0.1),
            dict(base, success=True, spl=0.6, path_length=6.0, min_clearance=0.2),
            dict(base, success=False, spl=0.0, path_length=1.0, min_clearance=-0.1)]
    recs = [dict(r, scene_index=i, trial=0) for i, r in enumerate(recs)]
    recs += [dict(r, method="ref") for r in recs]   # a reference for the paired tests
    write_tables(recs, tmp_path, "t", "cmd", reference="ref")
    row = next(csv.DictReader(open(tmp_path / "summary.csv")))
    assert float(row["path_m"]) == pytest.approx(5.0)   # over the successful runs
    report = (tmp_path / "report.md").read_text()
    table = report.split("## Table 1 —")[1].splitlines()
    head = next(line for line in table if line.startswith("| method"))
    assert head.split(" | ")[1:3] == ["SPL ↑", "path (m) ↓"]
    assert "| m | 0.70 [0.60, 0.80] | 5.0 [4.0, 6.0] |" in report   # each mean with its bootstrap interval
    assert "- path length: too few paired episodes: m" in report.split("## Who wins where")[1]


def test_reported_ompl_smoothness_does_not_depend_on_how_densely_a_path_is_sampled():
    """The report's OMPL smoothness resamples every path every 0.1 m first: the same arc sampled at
    100 or 5,000 vertices (a planner's sparse path against a controller's per-step one) reads the
    same, where OMPL's sum on the raw vertices grows with their number."""
    from grlsnam.navigation.metrics import path_ompl_smoothness, resample_by_arc_length

    def arc(n):
        t = np.linspace(0.0, np.pi / 2, n)
        return np.stack([2 * np.cos(t), 2 * np.sin(t)], 1)

    sparse, dense = arc(100), arc(5000)
    assert ompl_smoothness(dense) > 10 * ompl_smoothness(sparse)   # the raw sum counts vertices
    assert path_ompl_smoothness(dense) == pytest.approx(path_ompl_smoothness(sparse), rel=0.02)
    # a quarter circle of radius 2 m resampled every 0.1 m: about 31 vertices of curvature 1/2
    assert path_ompl_smoothness(dense) == pytest.approx((np.pi / 2 * 2 / 0.1) * 0.25, rel=0.05)
    r = resample_by_arc_length([[0, 0], [0, 0], [1, 0]], 0.3)
    assert np.allclose(r[:, 0], [0, 0.3, 0.6, 0.9, 1.0]) and np.allclose(r[:, 1], 0)
