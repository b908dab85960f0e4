"""python -m eval.studies.same_episodes: the check that a change of structure changed no episode."""

import json

from eval.studies import same_episodes as se


def _run(tmp_path, name, recs):
    d = tmp_path / name
    d.mkdir()
    (d / "episodes.jsonl").write_text("".join(json.dumps(r) + "\n" for r in recs))
    return str(d)


def test_only_the_wall_clock_may_differ(tmp_path, capsys):
    recs = [{"key": f"s|{i}|cbf", "success": i % 2 == 0, "min_clearance": 0.1 * i, "wall_s": 1.0 + i} for i in range(4)]
    a = _run(tmp_path, "a", recs)
    b = _run(tmp_path, "b", [{**r, "wall_s": 9.0} for r in recs])
    assert se.main([a, b]) == 0 and "the same episodes" in capsys.readouterr().out
    c = _run(tmp_path, "c", [{**r, "min_clearance": r["min_clearance"] + (1e-12 if i == 2 else 0)} for i, r in enumerate(recs)])
    assert se.main([a, c]) == 1
    out = capsys.readouterr().out
    assert "field 'min_clearance' differs in 1 episodes, e.g. s|2|cbf" in out and "the runs differ" in out
    d = _run(tmp_path, "d", recs[:3] + [{**recs[3], "extra": 1}])
    assert se.compare(se.read_episodes(a, "a"), se.read_episodes(d, "d"))["fields"] == {"extra": ["s|3|cbf"]}
    e = _run(tmp_path, "e", recs[:3])
    assert se.main([a, e]) == 1 and "1 keys only in" in capsys.readouterr().out
    assert se.main([a, b, "--ignore"]) == 1   # nothing ignored: the wall clock differs too


def test_bad_input_is_one_line_and_exit_2(tmp_path, capsys):
    a = _run(tmp_path, "a", [{"key": "k", "success": True}])
    assert se.main([a, str(tmp_path / "none")]) == 2
    err = capsys.readouterr().err.strip()
    assert "run_b" in err and len(err.splitlines()) == 1
    (tmp_path / "bad.jsonl").write_text('{"key": "k"}\nnot json\n')
    assert se.main([a, str(tmp_path / "bad.jsonl")]) == 2 and "run_b line 2: is not a JSON line" in capsys.readouterr().err
