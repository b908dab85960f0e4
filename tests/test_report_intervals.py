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


def _pair_recs(n, better_by, both_solve=True):
    """n episodes of a reference "ref" and a method "new" on the same (scene, trial), new's SPL
    ``better_by`` higher (plus a small spread), both successful."""
    out = []
    for i in range(n):
        base = {"split": "test-id", "scene_index": i, "trial": 0, "perturbation": "nominal", "error": None,
                "min_clearance": 0.1, "mapping_ratio": 0.2, "smoothness": 1.0}
        spl = 0.5 + 0.01 * (i % 5)
        out.append(dict(base, method="ref", success=True, spl=spl))
        out.append(dict(base, method="new", success=both_solve or i % 2 == 0, spl=spl + better_by + 0.001 * i))
    return out


def test_paired_quality_is_against_the_reference_on_the_episodes_both_solved():
    """Not the intersection of every method (one method that solves nothing left it empty): each
    method against the reference, the mean difference with its interval and the signed-rank p."""
    from eval.report import paired_lines

    recs = _pair_recs(20, 0.05) + [dict(r, method="never", success=False) for r in _pair_recs(20, 0.0)[::2]]
    lines = paired_lines(recs, ["ref", "new", "never"], "ref", "nominal")
    new = next(line for line in lines if line.startswith("| new |"))
    cells = [c.strip() for c in new.strip("|").split("|")]
    assert cells[1] == "20"                              # the 20 episodes both solved, not 0
    assert cells[2].startswith("0.0") and "(< 0.001)" in cells[2]   # Δ SPL = +0.05..+0.07, p < 0.001
    never = next(line for line in lines if line.startswith("| never |"))
    assert "| never | 0 |" in never


def test_who_wins_names_a_winner_only_where_the_paired_test_says_so():
    from eval.report import winner_lines

    text = "\n".join(winner_lines(_pair_recs(20, 0.05), ["ref", "new"], "ref", "nominal"))
    assert "SPL (successful runs): better: new (median Δ +0.06" in text   # 20 pairs, all higher: p < 0.001
    noisy = _pair_recs(20, 0.0)
    ref = [x["spl"] for x in noisy if x["method"] == "ref"]
    for i, r in enumerate(x for x in noisy if x["method"] == "new"):
        r["spl"] = ref[i] + (0.002 if i % 2 else -0.002) + (0.001 if i == 0 else 0.0)   # no consistent sign
    text = "\n".join(winner_lines(noisy, ["ref", "new"], "ref", "nominal"))
    assert "SPL (successful runs): no difference shown: new" in text
    few = "\n".join(winner_lines(_pair_recs(4, 0.05), ["ref", "new"], "ref", "nominal"))
    assert "too few paired episodes: new" in few                          # 4 pairs cannot reach p < 0.05
    verdicts = [line for line in few.splitlines() if line.startswith("- ")]
    assert verdicts and not any("worse:" in v or "better:" in v for v in verdicts)


def test_the_papers_printed_tables_only_where_the_suite_declares_its_protocol(tmp_path):
    recs = _pair_recs(8, 0.01)
    write_tables(recs, tmp_path, "mine", "test")
    assert "as printed" not in (tmp_path / "report.md").read_text()
    write_tables(recs, tmp_path, "paper", "test", paper_tables=("table1",))
    assert "The paper's Table 1 (as printed" in (tmp_path / "report.md").read_text()
    sev = [_rec("grlsnam", lvl, True, False) for lvl in ("nominal", "severe") for _ in range(3)]
    assert not any("as printed" in line for line in table6_lines(sev, ["grlsnam"], ["nominal", "severe"], printed=False))
    assert any("as printed" in line for line in table6_lines(sev, ["grlsnam"], ["nominal", "severe"], printed=True))


def test_who_wins_takes_the_direction_the_signed_rank_test_weighs():
    """One large outlier turns the mean's sign: 19 pairs a little worse, one far better. The line
    must not call the method better (the mean says so; the ranks say worse)."""
    from eval.report import winner_lines

    recs = _pair_recs(20, 0.0)
    ref = [x["spl"] for x in recs if x["method"] == "ref"]
    for i, r in enumerate(x for x in recs if x["method"] == "new"):
        r["spl"] = ref[i] + (1.0 if i == 0 else -0.01 - 0.001 * i)
    text = "\n".join(winner_lines(recs, ["ref", "new"], "ref", "nominal"))
    line = next(x for x in text.splitlines() if x.startswith("- SPL"))
    assert "worse: new" in line and "better" not in line
