"""The evaluation harness: suites, deterministic jobs, resume, crash records, report and figures."""

import itertools
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from eval.evaluate import build_suite, run_eval
from eval.runner import read_done, run_job, run_jobs
from eval.suite import jobs, load_suite, suite_from_dict
from grlsnam.coefficients import BOX
from grlsnam.errors import GrlsnamInputError


def small_suite():
    return suite_from_dict({"format": "grlsnam-suite/1", "name": "tiny",
                            "splits": [{"name": "test-id", "family": "test-id", "n": 2, "generators": ["gates"]},
                                       {"name": "test-ood", "family": "test-ood", "n": 1, "generators": ["gates"]}],
                            "methods": ["grlsnam", "deform-astar", "cbf"], "trials": 1}, base=None)


def test_builtin_suites_load_and_jobs_are_deterministic():
    from eval.suite import SUITE_DIR

    names = sorted(q.stem for q in SUITE_DIR.glob("*.json"))
    assert {"default", "full", "paper", "paper-full", "robustness", "learned"} <= set(names)
    for name in names:
        s = load_suite(name)
        js = jobs(s)
        assert js and [j["seed"] for j in js] == [j["seed"] for j in jobs(load_suite(name))]
        assert len({j["key"] for j in js}) == len(js)
    rob = load_suite("robustness")
    assert len(rob.perturbations) == 3
    # the experiment suites the docs cite load too (their trained checkpoints need not exist yet)
    draws = load_suite(str(SUITE_DIR / "experiments" / "robustness-train-draws.json"))
    by_policy = {}
    for m in draws.methods:
        by_policy.setdefault(m["name"].rsplit("-", 1)[0], set()).add(str(m.get("meta_policy")))
    assert sorted(by_policy) == ["best-constant", "constant", "learned"]
    assert all(len(v) == 1 for v in by_policy.values())          # three names, one policy each
    first = [j for j in jobs(draws) if j["trial"] == 0 and j["scene_index"] == 0 and j["perturbation"] == draws.perturbations[0]]
    assert len(first) == 9 and len({j["seed"] for j in first}) == 9       # each name draws its own noise
    assert len(jobs(load_suite("full"))) == 12 * 6 * 50


@pytest.mark.parametrize("bad, field", [
    ({"format": "x"}, "format"),
    ({"format": "grlsnam-suite/1", "name": "a", "splits": [{"name": "s", "family": "nope"}], "methods": ["cbf"]}, "splits[0].family"),
    ({"format": "grlsnam-suite/1", "name": "a", "splits": [{"name": "s", "family": "train"}], "methods": ["rrt"]}, "methods[0]"),
    ({"format": "grlsnam-suite/1", "name": "a", "splits": [{"name": "s", "family": "train"}], "methods": ["cbf"], "trials": 0}, "trials"),
])
def test_bad_suites_name_the_field(bad, field):
    with pytest.raises(GrlsnamInputError) as err:
        suite_from_dict(bad, base=None)
    assert err.value.field == field


def test_crashing_episode_is_recorded_not_raised():
    job = jobs(small_suite())[0]
    job = dict(job, scene_ref={"scene_file": "/nonexistent/scene.json"})
    rec = run_job(job)
    assert rec["termination"] == "error" and "scene" in rec["error"]


def test_run_report_and_resume(tmp_path):
    suite = small_suite()
    rows = run_eval(suite, tmp_path, workers=1, progress=False)
    lines = (tmp_path / "episodes.jsonl").read_text().splitlines()
    assert len(lines) == len(jobs(suite)) == 9
    for name in ("summary.csv", "report.md", "fig9_success.png", "fig9_pareto.png", "fig8_rollouts.png",
                 "fig10_trace.png", "fig4_field.png", "fig9_spl.png", "fig9_spl_straight.png",
                 "fig9_clearance_centre.png"):
        assert (tmp_path / name).exists(), name
    report = (tmp_path / "report.md").read_text()
    assert "paper's Table 1" in report and "Success rate per split" in report
    g = next(r for r in rows if r["method"] == "grlsnam" and r["split"] == "all")
    recs = [json.loads(l) for l in lines if json.loads(l)["method"] == "grlsnam"]
    assert g["episodes"] == 3 and g["successes"] == sum(r["success"] for r in recs)
    # the authors' definitions beside ours: reaching 0.05 m means having reached 0.30 m
    assert all(r["paper_success"] for r in recs if r["success"])
    assert g["paper_success_rate"] >= g["success_rate"] and "authors' definitions" in report
    header = (tmp_path / "summary.csv").read_text().splitlines()[0].split(",")
    assert {"paper_success_rate", "paper_spl", "paper_min_clearance", "paper_mapping_pct"} <= set(header)
    # an interrupted run: drop two records (one of them half-written) and resume
    (tmp_path / "episodes.jsonl").write_text("\n".join(lines[:-2]) + "\n" + lines[-2][: len(lines[-2]) // 2])
    before = read_done(tmp_path / "episodes.jsonl")
    assert len(before) == 7
    recs = run_jobs(jobs(suite), tmp_path, workers=1, resume=True, progress=False)
    assert len(recs) == 9 and len(read_done(tmp_path / "episodes.jsonl")) == 9
    again = {r["key"]: r["trajectory"] for r in recs}
    first = {json.loads(l)["key"]: json.loads(l)["trajectory"] for l in lines}
    assert again == first, "same seed, same results"


def test_parallel_workers_give_the_same_results(tmp_path):
    suite = suite_from_dict({"format": "grlsnam-suite/1", "name": "t2",
                             "splits": [{"name": "test-id", "family": "test-id", "n": 2, "generators": ["clutter"]}],
                             "methods": ["grlsnam", "potential-field"]}, base=None)
    a = run_jobs(jobs(suite), tmp_path / "a", workers=1, progress=False)
    b = run_jobs(jobs(suite), tmp_path / "b", workers=2, progress=False)
    assert [r["trajectory"] for r in a] == [r["trajectory"] for r in b]


def test_eval_cli_json_and_errors(tmp_path):
    scene = tmp_path / "s.json"
    r = subprocess.run([sys.executable, "-m", "grlsnam", "scene", "generate", "--generator", "gates", "--seed", "5",
                        "--out", str(scene)], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    r = subprocess.run([sys.executable, "-m", "grlsnam", "eval", "--scenes", str(scene), "--methods", "deform-astar,cbf",
                        "--out", str(tmp_path / "ev"), "--workers", "1", "--json"], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    rows = json.loads(r.stdout)
    assert {row["method"] for row in rows} == {"deform-astar", "cbf"}
    bad = subprocess.run([sys.executable, "-m", "grlsnam", "eval", "--suite", "nosuch", "--out", str(tmp_path / "x")],
                         capture_output=True, text=True)
    assert bad.returncode == 2 and "--suite" in bad.stderr and not (tmp_path / "x").exists()
    with pytest.raises(GrlsnamInputError, match="--methods"):
        build_suite(None, [str(scene)], ["bogus"])
    empty = subprocess.run([sys.executable, "-m", "grlsnam", "eval", "--scenes", str(scene), "--methods", "",
                            "--out", str(tmp_path / "y")], capture_output=True, text=True)
    assert empty.returncode == 2 and "--methods" in empty.stderr and not (tmp_path / "y").exists()


def test_an_interrupted_run_leaves_no_earlier_report_beside_its_episodes(tmp_path, monkeypatch):
    """report.md and summary.csv are made from the records at the end: a run (fresh or resumed)
    that stops before then must not leave an earlier run's beside its own episodes."""
    import eval.evaluate as ev

    for name in ("report.md", "summary.csv", "fig9_pareto.png"):
        (tmp_path / name).write_text("an earlier run's")

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(ev, "run_jobs", interrupted)
    with pytest.raises(KeyboardInterrupt):
        run_eval(small_suite(), tmp_path, workers=1, progress=False, resume=True)
    assert not (tmp_path / "report.md").exists() and not (tmp_path / "summary.csv").exists()
    assert (tmp_path / "fig9_pareto.png").exists()   # a resumed run keeps its figures until it redraws them
    with pytest.raises(KeyboardInterrupt):
        run_eval(small_suite(), tmp_path, workers=1, progress=False)
    assert not (tmp_path / "fig9_pareto.png").exists()


def test_family_split_can_start_at_a_scene_index():
    from eval.suite import suite_from_dict

    d = {"format": "grlsnam-suite/1", "name": "h", "splits": [{"name": "held-out", "family": "train", "n": 2,
                                                                 "first": 2000}], "methods": ["cbf"]}
    assert [j["scene_ref"]["index"] for j in jobs(suite_from_dict(d, base=None))] == [2000, 2001]
    d["splits"][0]["first"] = -1
    with pytest.raises(GrlsnamInputError, match=r"splits\[0\]\.first"):
        suite_from_dict(d, base=None)


GOOD = {"format": "grlsnam-suite/1", "name": "ok", "splits": [{"name": "s", "family": "train", "n": 1}], "methods": ["cbf"]}


@pytest.mark.parametrize("change, field", [
    ({"splits": {"name": "s"}}, "splits"), ({"splits": []}, "splits"),
    ({"splits": [{"name": "s", "family": "train", "n": 1e9}]}, "splits[0].n"),
    ({"splits": [{"name": "s", "family": "train", "n": True}]}, "splits[0].n"),
    ({"splits": [{"name": "s", "family": "train", "generators": ["maze"]}]}, "splits[0].generators"),
    ({"splits": [{"name": "s", "family": "train"}, {"name": "s", "family": "test-id"}]}, "splits[1]"),
    ({"splits": [{"name": "s", "dungeon": ["../../tests/data/dungeon/1.png"], "resolution": "0.05"}]}, "splits[0].resolution"),
    ({"splits": [{"name": "s", "scenes": ["missing.json"]}]}, "splits[0].scenes[0]"),
    ({"methods": []}, "methods"), ({"methods": ["cbf", "cbf"]}, "methods[1]"),
    ({"methods": [{"name": "g", "method": "grlsnam", "navigator": {"adapt": "no"}}]}, "methods[0].navigator.adapt"),
    ({"trials": -1}, "trials"), ({"trials": True}, "trials"), ({"start_jitter": "0.3"}, "start_jitter"),
    ({"perturbations": {"noise": 0.1}}, "perturbations"), ({"perturbations": [{"name": "p", "noise": "high"}]}, "perturbations[0]"),
    ({"name": "../../etc"}, "name"), ({"colour": "red"}, "colour"),
    ({"reference": "dwa"}, "reference"), ({"paper_tables": ["table2"]}, "paper_tables"),
    ({"paper_tables": "table1"}, "paper_tables"), ({"paper_tables": [["table1"]]}, "paper_tables"),
])
def test_every_malformed_suite_field_is_named(change, field):
    from eval.suite import SUITE_DIR

    with pytest.raises(GrlsnamInputError) as err:
        suite_from_dict(dict(GOOD, **change), base=SUITE_DIR)
    assert err.value.field == field


def test_bad_input_files_are_one_line_errors(tmp_path):
    (tmp_path / "latin1.json").write_bytes(b'{"name": "\xe9"}')
    (tmp_path / "deep.json").write_text("[" * 100000 + "]" * 100000)
    (tmp_path / "dir.json").mkdir()
    bad_scene = tmp_path / "scene.json"
    bad_scene.write_text('{"format": "grlsnam-scene/1"}')
    for f, why in (("latin1.json", "UTF-8"), ("deep.json", "nested"), ("dir.json", "directory")):
        with pytest.raises(GrlsnamInputError, match=why):
            load_suite(str(tmp_path / f))
    # a suite that references a bad scene, and --scenes given a PNG or a folder: exit 2, nothing written
    suite = tmp_path / "s.json"
    suite.write_text(json.dumps(dict(GOOD, splits=[{"name": "s", "scenes": [str(bad_scene)]}])))
    png = Path(__file__).parent / "data" / "dungeon" / "1.png"
    for args in (["--suite", str(suite)], ["--scenes", str(png)], ["--scenes", str(tmp_path)],
                 ["--scenes", str(bad_scene), "--suite", "default"], ["--suite", "default", "--trials", "0"]):
        r = subprocess.run([sys.executable, "-m", "grlsnam", "eval", *args, "--out", str(tmp_path / "out")],
                           capture_output=True, text=True)
        assert r.returncode == 2, (args, r.stderr)
        assert len(r.stderr.strip().splitlines()) == 1 and "Traceback" not in r.stderr, r.stderr
        assert not (tmp_path / "out").exists()


def test_method_params_reach_the_controller_and_the_digest():
    """A suite's controller parameters change the episode and its resume key; entries without
    params keep the key they had."""
    base = {"format": "grlsnam-suite/1", "name": "p",
            "splits": [{"name": "test-id", "family": "test-id", "n": 1, "generators": ["clutter"]}]}
    plain = suite_from_dict(dict(base, methods=[{"name": "c", "method": "cbf"}]), base=None)
    tuned = suite_from_dict(dict(base, methods=[{"name": "c", "method": "cbf", "params": {"k_nom": 3.0}}]), base=None)
    same = suite_from_dict(dict(base, methods=["cbf"]), base=None)
    jp, jt = jobs(plain)[0], jobs(tuned)[0]
    assert jp["key"] != jt["key"]
    # the digest without params is the one a job had before suites took params (766aa31ec63d), but for
    # the metrics version it carries (grlsnam.navigation.metrics: 2 since OMPL smoothness was
    # resampled, 3 since the SPL reference is any-angle)
    assert jp["digest"] == "1911a967ff53"
    assert jobs(same)[0]["method"] == {"name": "cbf", "method": "cbf", "navigator": {}, "meta_policy": None}
    rp, rt = run_job(jp), run_job(jt)
    assert rp["error"] is None and rt["error"] is None and rp["trajectory"] != rt["trajectory"]


def test_baseline_sweep_ranks_by_success_then_spl():
    from eval.studies.tune_baselines import GRIDS, rank, sweep_suite

    rows = [{"method": "cbf[k_nom=1.0]", "split": "train", "success_rate": 0.5, "spl_all": 0.9},
            {"method": "cbf[k_nom=3.0]", "split": "train", "success_rate": 0.75, "spl_all": 0.2},
            {"method": "cbf[k_nom=1.5]", "split": "train", "success_rate": 0.75, "spl_all": 0.4}]
    assert [r["method"] for r in rank(rows)["cbf"]] == ["cbf[k_nom=1.5]", "cbf[k_nom=3.0]", "cbf[k_nom=1.0]"]
    suite = sweep_suite(4)
    assert all(s["family"] == "train" for s in suite["splits"])  # tuned on train scenes only
    n = sum(len(list(itertools.product(*g.values()))) for g in GRIDS.values())
    assert len(suite_from_dict(suite, base=None).methods) == n


def test_report_has_the_deep_rl_table_and_policy_bytes_count(tmp_path):
    import shutil

    from grlsnam.baselines.deep_rl import CHECKPOINT_DIR

    d = {"format": "grlsnam-suite/1", "name": "rl-tiny",
         "splits": [{"name": "test-id", "family": "test-id", "n": 1, "generators": ["clutter"]}],
         "methods": ["ppo-kin", "ppo-coeff", "sac-coeff"]}
    run_eval(suite_from_dict(d, base=None), tmp_path / "r", workers=1, progress=False, figures_too=False)
    report = (tmp_path / "r" / "report.md").read_text()
    assert "algorithm × control" in report and "| PPO | coeff |" in report and "| SAC | coeff |" in report
    assert "Best control per algorithm" in report and "- `sac-coeff`: beta" in report
    rec = [json.loads(l) for l in (tmp_path / "r" / "episodes.jsonl").read_text().splitlines()]
    coeff = next(r for r in rec if r["method"] == "ppo-coeff")["coefficients"]
    assert all(BOX[k][0] <= v <= BOX[k][1] for k, v in coeff.items()) and coeff["mu"] != 0.1
    # a policy given by file counts by its bytes: another policy under the same name is other work
    shutil.copy(CHECKPOINT_DIR / "ppo-kin.zip", tmp_path / "p.zip")
    own = dict(d, methods=[{"name": "p", "method": "ppo-kin", "params": {"checkpoint": str(tmp_path / "p.zip")}}])
    k1 = jobs(suite_from_dict(own, base=None))[0]["key"]
    shutil.copy(CHECKPOINT_DIR / "ppo-dyn.zip", tmp_path / "p.zip")
    k2 = jobs(suite_from_dict(own, base=None))[0]["key"]
    assert k1 != k2
    shutil.copy(CHECKPOINT_DIR / "ppo-dyn.json", tmp_path / "p.json")   # its record says what it is
    with pytest.raises(GrlsnamInputError, match="control 'dyn'"):
        suite_from_dict(own, base=None)
    shutil.copy(CHECKPOINT_DIR / "ppo-coeff.zip", tmp_path / "p.zip")
    (tmp_path / "p.json").unlink()
    with pytest.raises(GrlsnamInputError, match="acts in 5 dimensions"):
        suite_from_dict(own, base=None)


def test_robustness_factors_split_a_level_into_its_parts():
    """Each variant switches exactly one thing against the level (a swapped field would give, e.g.,
    'kicks only' with sensing noise), and a level or method the suite lacks is a one-line error."""
    from eval.studies.robustness_factors import level_jobs, main, variants
    from grlsnam.navigation.sensing import MapUncertainty, SensingNoise

    v = {r["name"]: r for r in variants(0.1, 0.1, 0.7)}
    assert v["the level"]["noise"] == SensingNoise.from_level(0.1) and v["the level"]["kick"] == 0.1
    assert v["the level"]["damping"] == 0.7 and v["the level"]["mapping"] == MapUncertainty()
    assert v["the level, map at face value"]["mapping"] == MapUncertainty.off()
    assert not v["kicks only"]["noise"].active and v["kicks only"]["damping"] == 1.0
    assert v["sensing noise only"]["kick"] == 0.0 and v["sensing noise only"]["noise"].active
    only = v["only false_positive_rate"]["noise"]
    assert only == SensingNoise(false_positive_rate=0.2)
    assert v["sensing only, + inflation kappa=1"]["mapping"].inflation == 1.0
    picked, pert = level_jobs(load_suite("robustness-train"), "severe", "grlsnam")
    assert len(picked) == 18 and pert["noise"] == 0.10
    assert {j["method"]["name"] for j in picked} == {"grlsnam"}
    with pytest.raises(GrlsnamInputError, match="--level"):
        level_jobs(load_suite("robustness-train"), "nominal", "grlsnam")
    assert main(["--level", "extreme"]) == 2
    from eval.studies.robustness_factors import navigator_overrides

    d = navigator_overrides('{"T_y": 2, "stage": {"tentative_plans": false}, "adaptation": {"noise_boxes": false}}')
    assert d["T_y"] == 2 and not d["stage"].tentative_plans and not d["adaptation"].noise_boxes
    for bad, name in [('{"stage": {"tentativ": false}}', "--navigator.stage"),
                      ('{"adaptation": {"mu_box": [3, 1]}}', "adaptation.mu_box"), ('{"noise": 1}', "--navigator.noise")]:
        with pytest.raises(GrlsnamInputError, match=name):
            navigator_overrides(bad)


def test_ulp_sensitivity_nudges_the_start_by_one_ulp_and_refuses_bad_input(tmp_path, capsys, exact_starts):
    """The probe's second run differs from the first by the start alone, by the smallest step the
    navigator's float32 physics can take (a float64 ulp vanishes in the cast and measures nothing;
    a nudge of a metre, or of another field, would measure something else); an
    unknown method or a suite without GRL-SNAM is a one-line error with nothing written."""
    from eval.studies.ulp_sensitivity import PHYSICS_DTYPE, groups, main, nudged
    from grlsnam.navigation.navigator import Navigator, NavigatorConfig
    from grlsnam.world.families import family_scenes

    s = family_scenes("test-id", 1)[0]
    n = nudged(s)
    assert Navigator([s], NavigatorConfig(t_max=1)).model.np_dtype == PHYSICS_DTYPE   # the navigator's physics
    s32, n32 = s.start.astype(np.float32), n.start.astype(np.float32)
    assert np.all(n32 > s32) and np.all(np.nextafter(s32, np.float32(np.inf)) == n32)
    assert np.abs(n.start - s.start).max() < 1e-6
    assert np.array_equal(n.goal, s.goal) and np.array_equal(n.obstacles, s.obstacles) and n.robot == s.robot
    todo = [j for j in jobs(load_suite("learned")) if j["method"]["method"] == "grlsnam"]
    batches = groups(todo)
    assert sum(len(v) for v in batches.values()) == len(todo) == 180
    assert {k[0] for k in batches} == {"grlsnam", "grlsnam-best-constant", "grlsnam-learned"}
    out = tmp_path / "u"
    assert main(["--suite", "learned", "--method", "nope", "--out", str(out)]) == 2
    assert "--method" in capsys.readouterr().err and not out.exists()
    no_grlsnam = tmp_path / "cbf-only.json"
    no_grlsnam.write_text(json.dumps({"format": "grlsnam-suite/1", "name": "cbf-only", "methods": ["cbf"],
                                      "splits": [{"name": "test-id", "family": "test-id", "n": 1}]}))
    assert main(["--suite", str(no_grlsnam), "--out", str(out)]) == 2
    assert "GRL-SNAM" in capsys.readouterr().err and not out.exists()


def test_paired_success_counts_the_discordant_episodes_and_tests_them():
    """Each method against the first on the same (scene, trial): the episodes only one of the two
    solved, and the exact sign test on them (5 against 2: p = 0.453; 9 against 0: p = 0.004). Counting
    concordant pairs, pairing across splits or trials, or swapping the two columns would fail."""
    from eval.report import discordant_lines

    def rec(split, i, trial, method, ok):
        return {"split": split, "scene_index": i, "trial": trial, "method": method, "success": ok,
                "perturbation": "nominal"}

    outcomes = [(True, True)] * 20 + [(False, True)] * 5 + [(True, False)] * 2 + [(False, False)] * 3
    records = []
    for i, (a, b) in enumerate(outcomes):
        records += [rec("s1", i, 0, "ref", a), rec("s1", i, 0, "new", b)]
        records += [rec("s1", i, 1, "ref", False), rec("s1", i, 1, "new", False)]   # another trial: both fail
    records += [rec("s2", i, 0, "ref", False) for i in range(9)] + [rec("s2", i, 0, "new", True) for i in range(9)]
    lines = discordant_lines(records, ["ref", "new"], "ref", ["s1", "s2"], "nominal")
    rows = [ln for ln in lines if ln.startswith(("| s1 ", "| s2 "))]
    assert rows[0] == "| s1 | new | 60 | 5 | 2 | 0.45 |"
    assert rows[1] == "| s2 | new | 9 | 9 | 0 | 0.0039 |"
    assert "nominal" in lines[0]
    assert discordant_lines(records, ["ref"], "ref", ["s1"], "nominal") == []
    swapped = discordant_lines(records, ["ref", "new"], "new", ["s1"], "nominal")   # a declared reference
    assert "| s1 | ref | 60 | 2 | 5 | 0.45 |" in swapped


def test_a_meta_policy_is_named_alike_everywhere(tmp_path):
    """constant, learned or a checkpoint file: in a suite entry, in eval --meta-policy (with --scenes
    or --methods) and in navigate (grlsnam.learning.choice); a suite's "learned" was refused as
    'checkpoint not found' though navigate took it."""
    from eval.evaluate import build_suite
    from eval.suite import _method_entry
    from grlsnam.learning.meta_policy_net import default_checkpoint
    from grlsnam.world.scene import Scene

    shipped = str(default_checkpoint())
    assert _method_entry({"name": "g", "method": "grlsnam", "meta_policy": "learned"}, 0)["meta_policy"] == shipped
    assert _method_entry({"name": "g", "method": "grlsnam", "meta_policy": "constant"}, 0)["meta_policy"] is None
    assert _method_entry({"name": "g", "method": "grlsnam", "meta_policy": shipped}, 0)["meta_policy"] == shipped
    with pytest.raises(GrlsnamInputError, match=r"methods\[0\]\.meta_policy"):
        _method_entry({"name": "g", "method": "grlsnam", "meta_policy": "learnt"}, 0)
    junk = tmp_path / "junk.pt"
    junk.write_bytes(b"not a checkpoint")
    with pytest.raises(GrlsnamInputError, match=r"methods\[0\]\.meta_policy"):
        _method_entry({"name": "g", "method": "grlsnam", "meta_policy": str(junk)}, 0)
    scene = Scene("s", [0, 0, 4, 2], [0.5, 1.0], [3.5, 1.0], np.zeros((0, 3))).save(tmp_path / "s.json")
    s = build_suite(None, scenes=[str(scene)], methods=["grlsnam", "cbf"], meta_policy="learned")
    assert [m["meta_policy"] for m in s.methods] == [shipped, None]
    with pytest.raises(GrlsnamInputError, match="--meta-policy"):
        build_suite("default", meta_policy="learned")          # a suite file names its own
    with pytest.raises(GrlsnamInputError, match="--meta-policy"):
        build_suite(None, scenes=[str(scene)], methods=["cbf"], meta_policy="learned")   # no method takes one


def test_the_eval_bar_counts_successes_as_they_come():
    from eval.runner import SuccessTally

    recs = [{"method": "grlsnam", "success": True}, {"method": "cbf", "success": False},
            {"method": "grlsnam", "success": True}, {"method": "cbf", "success": True, "termination": "success"}]
    assert str(SuccessTally(recs)) == "3/4 solved (grlsnam 2/2, cbf 1/2)"
    tally = SuccessTally(recs[:3])
    tally.add(recs[3])                                    # as episodes end
    assert str(tally) == "3/4 solved (grlsnam 2/2, cbf 1/2)"
    many = [{"method": f"m{i}", "success": i % 2 == 0} for i in range(6)]
    assert str(SuccessTally(many)) == "3/6 solved (m0 1/1, m1 0/1, m2 1/1, m3 0/1, ...)"


def test_path_efficiency_study_refuses_bad_input_and_compares_what_it_says(tmp_path, capsys):
    from eval.studies import path_efficiency as pe

    assert pe.main(["--n", "1", "--out", str(tmp_path / "x.json")]) == 2
    assert pe.main(["--generators", "paper,nope", "--out", str(tmp_path / "x.json")]) == 2
    assert "nope" in capsys.readouterr().err
    v = pe.variants()
    assert v["stage margin 5 cm"].stage.margin == 0.05 and v["shipped"].stage.margin == 0.0
    assert v["whole map sensed"].sensor.h_min == pe.FULL_MAP and v["shipped"].sensor.h_max < pe.FULL_MAP
    # the geometry bounds carry their intervals; a point fits wherever the ring does, so it scores at least as much
    b = pe.bounds("paper-e1", 3)
    for name in ("r_min", "authors_r_min", "point"):
        for m in ("mean", "mean_with_reach"):
            lo, hi = b[name][f"{m}_interval"]
            assert lo <= b[name][m] <= hi, (name, m)
    assert b["point"]["mean"] >= b["authors_r_min"]["mean"] >= b["r_min"]["mean"]
    assert b["r_min"]["mean_with_reach"] >= b["r_min"]["mean"]


def test_box_panel_draws_one_box_per_method_and_split(tmp_path, monkeypatch):
    """Fig. 9's box plots keep the splits apart (the paper's Fig. 9 does): one box per method and
    split, each over that split's successful runs only."""
    from eval import figures

    recs = [{"method": m, "split": sp, "success": True, "spl": v, "error": None}
            for m in ("a", "b") for sp, v in (("test-id", 0.9), ("test-ood", 0.5)) for _ in range(3)]
    recs.append({"method": "a", "split": "test-id", "success": False, "spl": 0.0, "error": None})
    drawn = []
    real = figures.plt.Axes.boxplot

    def spy(ax, data, *a, **kw):
        drawn.append(([list(d) for d in data], list(kw["positions"])))
        return real(ax, data, *a, **kw)

    monkeypatch.setattr(figures.plt.Axes, "boxplot", spy)
    figures.box_panel(recs, ["a", "b"], ["test-id", "test-ood"], "spl", "success", "SPL", tmp_path / "x.png")
    assert (tmp_path / "x.png").exists() and len(drawn) == 2          # one call per split
    (id_data, id_pos), (ood_data, ood_pos) = drawn
    assert id_data == [[0.9] * 3, [0.9] * 3] and ood_data == [[0.5] * 3, [0.5] * 3]   # the failure is left out
    assert all(p < q for p, q in zip(id_pos, ood_pos))               # side by side, not pooled


def test_table5_rows_carry_the_reports_intervals():
    """Table 5's cells are the reports' cells: a 0/1 collisions column gets a Wilson interval (never a
    zero-width one when nothing collides), min clearance is over the successful runs only, and the
    success cell counts every episode of the variant."""
    from eval.studies.tables import table5_table

    def rec(name, ok, clearance, i):
        return {"method": name, "split": "test-id", "perturbation": "nominal", "error": None, "success": ok,
                "termination": "success" if ok else "collision", "collisions": 0 if ok else 1,
                "min_clearance": clearance, "spl": 0.9 if ok else 0.0, "smoothness": 1.0 + 0.01 * i,
                "barrier_violations": 0, "scene": f"s{i}"}

    recs = [rec("a", True, 0.05, i) for i in range(10)] + [rec("b", i < 8, 0.05 if i < 8 else -0.01, i)
                                                        for i in range(10)]
    rows = {r.split(" | ")[0][2:]: r.split(" | ") for r in table5_table(recs, ["a", "b"]) if r.startswith("| a") or r.startswith("| b")}
    assert rows["a"][1] == "1.00 [0.72, 1.00]" and rows["a"][2] == "0.000 [0.000, 0.278]"
    assert rows["b"][1] == "0.80 [0.49, 0.94]" and rows["b"][2].startswith("0.200 [")
    assert rows["b"][3] == "0.050 [0.050, 0.050]"        # the two failures' negative clearance left out
    assert rows["a"][7] == "10 |" and rows["b"][7] == "10 |"
