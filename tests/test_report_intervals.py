"""The report's intervals and its Table 6: the paper's rule first, the strict rule beside it."""

from eval.report import safety_lines, table6_lines, write_tables


def _rec(method, pert, success, through, **kw):
    return {"method": method, "split": "test-id", "perturbation": pert, "success": success, "error": None,
            "spl": 0.8 if success else 0.0, "min_clearance": 0.05, "contact_events": 0 if success else 2,
            "config": {"through_contact": through}, "scene_index": 0, "trial": 0, **kw}


def test_table6_puts_the_papers_rule_first_with_intervals_and_the_strict_rule_beside_it():
    recs = ([_rec("grlsnam", "severe", i < 3, False, sensed_penetrations=0) for i in range(10)]         # strict: 3/10
            + [_rec("grlsnam (through contact)", "severe", i < 9, True, sensed_penetrations=0) for i in range(10)])
    lines = table6_lines(recs, ["grlsnam", "grlsnam (through contact)"], ["severe"])
    header = next(line for line in lines if line.startswith("| policy"))
    assert header.index("paper's rule") < header.index("strict rule")
    rows = [line for line in lines if line.startswith("| grlsnam |")]
    assert len(rows) == 1                      # one row per policy and level, both rules in it
    cells = [c.strip() for c in rows[0].strip("|").split("|")]
    assert cells[2].startswith("90.0 [") and cells[3].startswith("30.0 [")   # 9/10 paper's rule, 3/10 strict
    assert cells[-1] == "10 / 10"
    lo, hi = (float(x) for x in cells[2].split("[")[1].rstrip("]").split(","))
    assert 55 < lo < 60 and 98 < hi < 99.5     # Wilson's interval of 9/10 (59.6, 98.2)


def test_safety_line_counts_sensed_penetrations_and_unsensed_contacts():
    recs = [_rec("grlsnam", "nominal", True, False, sensed_penetrations=0, true_contacts_unsensed=0, collisions=0),
            _rec("grlsnam", "nominal", False, False, sensed_penetrations=0, true_contacts_unsensed=1, collisions=1),
            {"method": "cbf", "split": "test-id", "success": True, "error": None}]
    text = "\n".join(safety_lines(recs))
    assert "2 episodes of the ring methods: **0** steps entered the sensed map" in text
    assert "1 episodes touched the true map, in 1 steps clear of the sensed map" in text
    assert safety_lines([recs[2]]) == []


def test_success_per_split_carries_wilson_intervals_and_n(tmp_path):
    recs = [dict(_rec("grlsnam", "nominal", i < 29, False), scene_index=i, spl=0.9 if i < 29 else 0.0,
                 detour=1.1, mapping_ratio=0.3, smoothness=1.0, spl_straight=0.8, steps=100, wall_s=1.0,
                 collisions=0, mean_clearance=0.1) for i in range(30)]
    write_tables(recs, tmp_path, "toy", "test")
    report = (tmp_path / "report.md").read_text()
    assert "| grlsnam | 0.97 [0.83, 0.99] (n = 30) |" in report
    assert "0.90 [0.90, 0.90]" in report          # SPL over the successful runs, all equal: a zero-width interval
