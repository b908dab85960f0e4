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
    out = sc.reevaluate(tmp_path / "l", tmp_path / "lt", tmp_path / "r", dest=ckpt)
    saved = json.loads(ckpt.with_suffix(".json").read_text())
    assert saved == out and saved["held_out_loss"] == {"step_0": 0.7} and saved["evaluation"] == {"new": True}
    assert saved["robustness"] == {"new": True} and saved["evaluated_episodes"] == {"learned": 120}
    ckpt.write_bytes(b"other weights")   # a file the record does not describe
    with pytest.raises(GrlsnamInputError, match="ship it with --train"):
        sc.reevaluate(tmp_path / "l", tmp_path / "lt", tmp_path / "r", dest=ckpt)
