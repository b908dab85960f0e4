"""``python -m eval.studies.ship_checkpoint --evaluation-only``: a record's suite fields made anew, its
training fields kept, and only for the very file it records."""

import json

import pytest

from eval.studies import ship_checkpoint as sc
from grlsnam.errors import GrlsnamInputError


def test_evaluation_only_keeps_training_fields_and_refuses_another_file(tmp_path, monkeypatch):
    ckpt = tmp_path / "meta_policy_default.pt"
    ckpt.write_bytes(b"weights")
    record = {"checkpoint": ckpt.name, "sha256": sc._sha256(ckpt), "held_out_loss": {"step_0": 0.7},
              "evaluation": {"old": True}, "robustness": {"old": True}, "default_for_eval": False}
    ckpt.with_suffix(".json").write_text(json.dumps(record))
    fresh = {"evaluated_episodes": {"learned": 120}, "evaluation": {"new": True}, "robustness": {"new": True},
             "default_for_eval": False, "why_not_default": "short"}
    monkeypatch.setattr(sc, "evaluation_part", lambda *a: dict(fresh))
    out = sc.reevaluate(tmp_path / "l", tmp_path / "lt", tmp_path / "r", tmp_path / "ll", dest=ckpt)
    saved = json.loads(ckpt.with_suffix(".json").read_text())
    assert saved == out and saved["held_out_loss"] == {"step_0": 0.7} and saved["evaluation"] == {"new": True}
    assert saved["robustness"] == {"new": True} and saved["evaluated_episodes"] == {"learned": 120}
    ckpt.write_bytes(b"other weights")   # a file the record does not describe
    with pytest.raises(GrlsnamInputError, match="ship it with --train"):
        sc.reevaluate(tmp_path / "l", tmp_path / "lt", tmp_path / "r", tmp_path / "ll", dest=ckpt)


def _records(spl_by_method: dict, n: int = 20) -> list:
    rng = __import__("numpy").random.default_rng(0)
    out = []
    for i in range(n):
        for m, base in spl_by_method.items():
            out.append({"split": "test-id", "scene_index": i, "trial": 0, "method": m, "perturbation": None,
                        "error": None, "success": True, "termination": "success",
                        "spl": base + 0.01 * rng.uniform()})
    return out


def _robustness(strict: int, contact: int) -> list:
    rows = []
    for m, k in ((sc.LEARNED, strict), (sc.LEARNED + " (through contact)", contact)):
        rows.append({"split": "test-id", "method": m, "perturbation": "severe (0.10, 0.7)", "successes": str(k),
                     "episodes": "30"})
    return rows


def test_issue_27s_rule_needs_both_references_beaten_and_both_severe_numbers():
    """The default-for-eval rule: learned strictly better in SPL (all episodes, paired) than the best
    constant and E.2 on learned-large, no fewer successes or more collisions, and the severe level's
    two rates (60 % strict, 93 % paper's rule)."""
    good = _records({sc.LEARNED: 0.95, sc.BEST: 0.90, sc.CONSTANT: 0.91})
    holds, short, paired = sc.acceptance(good, _robustness(18, 28))
    assert holds and not short and paired[sc.BEST]["spl_all"]["strictly_better"]
    tie = _records({sc.LEARNED: 0.90, sc.BEST: 0.95, sc.CONSTANT: 0.85})   # only the best constant wins
    holds, short, _ = sc.acceptance(tie, _robustness(18, 28))
    assert not holds and len(short) == 1 and sc.BEST in short[0]
    holds, short, _ = sc.acceptance(good, _robustness(17, 27))              # 56.7 % and 90 %
    assert not holds and len(short) == 2 and "first-contact" in short[0] and "paper's rule" in short[1]
    crash = [dict(r, success=False, termination="collision") if r["method"] == sc.LEARNED and r["scene_index"] == 0
             else r for r in good]                                         # one learned collision
    holds, short, _ = sc.acceptance(crash, _robustness(18, 28))
    assert not holds and any("fewer successes" in x for x in short) and any("more collisions" in x for x in short)


def test_learning_claims_count_an_error_as_a_failure_and_keep_perturbations_apart():
    from eval.studies.learning_claims import compare

    recs = _records({sc.LEARNED: 0.95, sc.BEST: 0.90}, n=8)
    recs = [dict(r, error="boom", success=True, spl=0.99) if r["method"] == sc.LEARNED and r["scene_index"] == 0
            else r for r in recs]
    c = compare(recs, sc.LEARNED, sc.BEST, None)
    assert c["pairs"] == 8 and c["success"]["method"] == 7 and c["success"]["only_reference"] == 1
    assert c["spl_all"]["reference_better"] == 1 and c["spl_all"]["method_better"] == 7
    other = [dict(r, perturbation="severe") for r in recs]                 # a second level of the same scenes
    both = compare(recs + other, sc.LEARNED, sc.BEST, None)
    assert both["pairs"] == 16 and compare(recs + other, sc.LEARNED, sc.BEST, None, "severe")["pairs"] == 8
