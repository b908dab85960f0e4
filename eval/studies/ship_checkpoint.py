"""Ship a trained meta-policy and its best-constant reference: write the records
``meta_policy_default.json`` and ``meta_policy_best_constant.json`` of the checkpoints in
``grlsnam/checkpoints/`` from the files the commands wrote, so that no number in a record is typed
by hand. The order: train both (``training/configs/default.json`` to ``results/train``,
``training/configs/best_constant.json`` to ``results/train-best-constant``), copy each run's
``meta_policy.pt`` there, run the four suites (they evaluate the shipped files), then run this tool.

    python -m eval.studies.ship_checkpoint [--train results/train] [--best-constant results/train-best-constant]
        [--learned results/learned] [--learned-train results/learned-train] [--robustness results/robustness]
        [--learned-large results/learned-large] [--evaluation-only]

It refuses (exit 2) unless each shipped file has its training run's bytes and every episode of the
four suites was run on them (each record's key carries a digest of the checkpoint's bytes).
The learned record holds the training command, seed, times and data, the teacher against the
constant policy on its windows, the held-out loss and task objective, the suites' success, SPL and
clearance for E.2, the best constant and the learned policy, and whether issue 27's acceptance rule
makes the learned policy the default: on ``learned-large`` (300 unseen scenes) strictly better in
SPL over all episodes than both the best constant and E.2 (paired Wilcoxon p < 0.05) and no worse
in success or collisions, and at the robustness suite's severe level >= 60 % under the
first-contact rule and >= 93 % under the paper's rule. ``--evaluation-only`` keeps the training
fields and makes the suite fields anew, for when the navigator changed and the checkpoints did not.
"""

from __future__ import annotations

import argparse
import csv
import hashlib
import sys
from pathlib import Path

import numpy as np
import torch

from grlsnam import jsonio
from grlsnam.errors import GrlsnamInputError
from grlsnam.learning.meta_policy_net import load_checkpoint, tokens_to_tensors
from grlsnam.navigation.meta_policy import Tokens

from ..runner import read_done
from ..suite import jobs, load_suite
from .learning_claims import compare

ROOT = Path(__file__).resolve().parents[2]
SHIPPED = ROOT / "grlsnam" / "checkpoints" / "meta_policy_default.pt"
BEST_CONSTANT = SHIPPED.with_name("meta_policy_best_constant.pt")
TRAIN_COMMAND = "grlsnam train --config training/configs/default.json --out results/train"
BEST_CONSTANT_COMMAND = "grlsnam train --config training/configs/best_constant.json --out results/train-best-constant"
SEVERE_STRICT_TARGET = 0.60        # issue 27: the severe level under the first-contact rule
SEVERE_PAPER_RULE_TARGET = 0.93    # ... and under the paper's rule (contacts counted, the run goes on)
LEARNED, BEST, CONSTANT = "grlsnam-learned", "grlsnam-best-constant", "grlsnam"


def _sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def check_evaluated(folder: Path, suite_name: str) -> dict:
    """The suite's episodes in ``folder`` are exactly this suite's jobs on today's files (the
    shipped checkpoint's bytes among them); returns them, by key."""
    path = folder / "episodes.jsonl"
    if not path.exists():
        raise GrlsnamInputError("episodes", str(path), f"file not found: run grlsnam eval --suite {suite_name} first")
    want = {j["key"] for j in jobs(load_suite(suite_name))}
    done = read_done(path)   # the runner's own reader (a line cut by a kill counts as missing)
    have = set(done)
    if have != want:
        raise GrlsnamInputError("episodes", str(path), f"not the {suite_name} suite run on the shipped checkpoint "
                                f"({len(want - have)} of its {len(want)} episodes missing or run on other files): "
                                f"rerun grlsnam eval --suite {suite_name}")
    return done


def _summary(folder: Path) -> list[dict]:
    path = folder / "summary.csv"
    if not path.exists():
        raise GrlsnamInputError("summary", str(path), "file not found: run the suite first")
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


def _row(rows, split: str, method: str, perturbation: str | None = None) -> dict:
    for r in rows:
        if r["split"] == split and r["method"] == method and (perturbation is None or perturbation in r["perturbation"]):
            return r
    raise GrlsnamInputError("summary", f"{split}/{method}/{perturbation}", "no such row")


def _only_split(rows) -> str:
    """The robustness suite's split ("all" when it has several)."""
    names = {r["split"] for r in rows}
    return "all" if "all" in names else sorted(names)[0]


def _ran(r: dict) -> int:
    """Episodes that ran (summary.csv's means are over these: errors are left out)."""
    return int(r["episodes"]) - int(r.get("errors") or 0)


def _count(r: dict, key: str = "collisions", label: str = "collision") -> str:
    """'s/n' with the episodes' total of ``key`` (a per-episode mean in summary.csv), if any."""
    n = round(float(r[key]) * _ran(r)) if r.get(key) not in ("", None) else 0
    text = f"{r['successes']}/{r['episodes']}"
    return text + (f" ({n} {label}{'s' if n > 1 else ''})" if n else "")


def _num(r: dict, key: str, digits: int = 3):
    return None if r.get(key) in ("", None) else round(float(r[key]), digits)


def acceptance(large_records: list[dict], robustness_rows) -> tuple[bool, list[str], dict]:
    """Issue 27's rule: (holds, the reasons it does not, the paired comparisons on learned-large)."""
    short, paired = [], {}
    for ref in (BEST, CONSTANT):
        c = compare(large_records, LEARNED, ref, None)
        paired[ref] = c
        spl = c["spl_all"]
        if not spl["strictly_better"]:
            short.append(f"learned-large: not strictly better in SPL over all episodes than {ref} ({spl['method']} "
                         f"against {spl['reference']}, mean paired difference {spl['mean_difference']}, "
                         f"Wilcoxon p = {spl['wilcoxon_p']:.2g})" if spl["wilcoxon_p"] is not None else
                         f"learned-large: too few pairs against {ref}")
        if c["success"]["method"] < c["success"]["reference"]:
            short.append(f"learned-large: fewer successes than {ref} ({c['success']['method']} against "
                         f"{c['success']['reference']} of {c['pairs']})")
        if c["collisions"]["method"] > c["collisions"]["reference"]:
            short.append(f"learned-large: more collisions than {ref} ({c['collisions']['method']} against "
                         f"{c['collisions']['reference']})")
    split = _only_split(robustness_rows)
    for method, target, rule in ((LEARNED, SEVERE_STRICT_TARGET, "first-contact rule"),
                                 (LEARNED + " (through contact)", SEVERE_PAPER_RULE_TARGET, "paper's rule")):
        severe = _row(robustness_rows, split, method, "severe")
        rate = int(severe["successes"]) / max(int(severe["episodes"]), 1)   # an error counts as a failure
        if rate < target:
            short.append(f"robustness severe level, {rule}: learned {severe['successes']}/{severe['episodes']} "
                         f"({100 * rate:.1f} %) against the {100 * target:.0f} % asked")
    return not short, short, paired


POLICIES = (("constant", CONSTANT), ("best_constant", BEST), ("learned", LEARNED))


def evaluation_part(learned: Path, learned_train: Path, robustness: Path, learned_large: Path) -> dict:
    """The record's fields that the four suites give: episodes, success, SPL, clearance of E.2, the
    best constant and the learned policy, the robustness levels, the paired comparisons on
    learned-large and the acceptance rule's verdict (each suite checked to be the shipped files')."""
    done = {name: check_evaluated(folder, name) for name, folder in
            (("learned", learned), ("learned-train", learned_train), ("robustness", robustness),
             ("learned-large", learned_large))}
    lr, lt, rb = _summary(learned), _summary(learned_train), _summary(robustness)
    holds, short, paired = acceptance(list(done["learned-large"].values()), rb)
    per_policy = lambda rows, split, key, fn: {name: fn(_row(rows, split, m), key) for name, m in POLICIES}
    split_pair = lambda key, fn: {s: per_policy(lr, s, key, fn) for s in ("test-id", "test-ood")}

    def level(name, method, contact=False):
        row = _row(rb, _only_split(rb), method + (" (through contact)" if contact else ""), name)
        return _count(row, "contact_events", "contact") if contact else _count(row)

    robust = {"command": f"grlsnam eval --suite robustness --out {robustness.as_posix()}"}
    for name in ("mild", "severe"):
        robust[f"{name}_success"] = {k: level(name, m) for k, m in POLICIES}
        robust[f"{name}_success_through_contact"] = {k: level(name, m, True) for k, m in POLICIES}
    return {
        "evaluated_episodes": {name: len(d) for name, d in done.items()},
        "evaluation": {
            "command": f"grlsnam eval --suite learned --out {learned.as_posix()}",
            "success": split_pair(None, lambda r, _: _count(r)),
            "spl_all_episodes": split_pair("spl_all", _num),
            "min_clearance_successful": split_pair("min_clearance", _num),
            "held_out_train": {"command": f"grlsnam eval --suite learned-train --out {learned_train.as_posix()}",
                               "success": per_policy(lt, _only_split(lt), None, lambda r, _: _count(r)),
                               "spl_all_episodes": per_policy(lt, _only_split(lt), "spl_all", _num)},
        },
        "learned_large_paired": {"command": f"python -m eval.studies.learning_claims {learned_large.as_posix()}",
                                 **paired},
        "robustness": robust,
        "default_for_eval": holds,
        "why_not_default": None if holds else "issue 27's rule (every number must hold): " + "; ".join(short),
    }


def _held_out(log_path: Path, column: str) -> dict:
    with open(log_path, newline="") as fh:
        return {f"step_{int(r['step'])}": round(float(r[column]), 4) for r in csv.DictReader(fh)
                if r.get(column) not in ("", None)}


def _training_fields(train: Path, command: str, shipped: Path) -> tuple[dict, object, dict]:
    """The fields a training run's files give (the shipped file checked to be the run's bytes), and
    the run's network and checkpoint record (loaded once)."""
    for f in (train / "meta_policy.pt", train / "train_log.csv", shipped):
        if not f.exists():
            raise GrlsnamInputError("file", str(f), "not found")
    if _sha256(train / "meta_policy.pt") != _sha256(shipped):
        raise GrlsnamInputError("checkpoint", str(shipped), f"is not {train / 'meta_policy.pt'}: copy it there, "
                                "rerun the learned, learned-train, robustness and learned-large suites, then ship")
    net, extra = load_checkpoint(train / "meta_policy.pt")
    return {
        "checkpoint": shipped.name,
        "command": command,
        "seed": extra.get("seed"),
        "steps": extra.get("step"),
        "skipped_steps": extra.get("skipped_steps"),
        "wall_s": {"dataset_and_teacher": round(float(extra.get("dataset_wall_s", 0.0)), 1),
                   "training": round(float(extra.get("train_wall_s", 0.0)), 1)},
        "sha256": _sha256(shipped),
        "machine": extra.get("machine"),
        "dataset_windows": extra.get("dataset_windows"),
        "validation_windows": extra.get("validation_windows"),
        "held_out_loss": _held_out(train / "train_log.csv", "val_loss"),
        "held_out_task_objective": _held_out(train / "train_log.csv", "val_task"),
    }, net, extra


def best_constant_record(train: Path, dest: Path = BEST_CONSTANT) -> dict:
    """The best-constant reference's record: its training fields and the five numbers it found."""
    rec, net, _ = _training_fields(train, BEST_CONSTANT_COMMAND, dest)
    if not net.config.constant:
        raise GrlsnamInputError("checkpoint", str(dest), "is not a constant (network.constant) checkpoint")
    tok = Tokens(np.zeros((1, 5)), np.zeros(5), np.ones(3))
    with torch.no_grad():
        out = net(*tokens_to_tensors([tok], net.config.max_obstacles))
    rec["coefficients"] = {k: round(float(v.reshape(-1)[0]), 4) for k, v in out.items()}
    return rec


def build_record(train: Path, learned: Path, learned_train: Path, robustness: Path, learned_large: Path,
                 shipped: Path = SHIPPED) -> dict:
    rec, _, extra = _training_fields(train, TRAIN_COMMAND, shipped)
    evaluated = evaluation_part(learned, learned_train, robustness, learned_large)
    held = {k: rec.pop(k) for k in ("held_out_loss", "held_out_task_objective")}
    return {
        **rec,
        "evaluated_episodes": evaluated.pop("evaluated_episodes"),
        "teacher_on_training_windows": extra.get("teacher_on_windows", {}),
        "teacher_on_validation_windows": jsonio.read(train / "validation" / "manifest.json",
                                                     "validation manifest").get("scores_on_windows"),
        **held,
        **evaluated,
    }


def reevaluate(learned: Path, learned_train: Path, robustness: Path, learned_large: Path, dest: Path = SHIPPED) -> dict:
    """``--evaluation-only``: the shipped record's suite fields made anew from the four suites (run
    with today's code on the shipped file), its training fields kept as that training run wrote them
    (its ``machine`` field dates it): the suites say how today's navigator runs the same network."""
    record_path = dest.with_suffix(".json")
    record = jsonio.read(record_path, "checkpoint record")
    if record.get("sha256") != _sha256(dest):
        raise GrlsnamInputError("checkpoint", str(dest), f"is not the file {record_path.name} records: ship it with --train")
    record.update(evaluation_part(learned, learned_train, robustness, learned_large))
    jsonio.write(record_path, record, indent=1)
    return record


def ship(train: Path, best: Path, learned: Path, learned_train: Path, robustness: Path, learned_large: Path,
         dest: Path = SHIPPED, best_dest: Path = BEST_CONSTANT) -> dict:
    best_rec = best_constant_record(best, best_dest)
    record = build_record(train, learned, learned_train, robustness, learned_large, dest)
    load_checkpoint(dest)   # what is shipped loads
    jsonio.write(best_dest.with_suffix(".json"), best_rec, indent=1)
    jsonio.write(dest.with_suffix(".json"), record, indent=1)
    return record


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m eval.studies.ship_checkpoint", description=__doc__.split("\n\n")[0])
    ap.add_argument("--train", default="results/train", help="the training run's output folder")
    ap.add_argument("--learned", default="results/learned", help="grlsnam eval --suite learned output")
    ap.add_argument("--learned-train", default="results/learned-train", help="grlsnam eval --suite learned-train output")
    ap.add_argument("--robustness", default="results/robustness", help="grlsnam eval --suite robustness output")
    ap.add_argument("--learned-large", default="results/learned-large", help="grlsnam eval --suite learned-large output")
    ap.add_argument("--best-constant", default="results/train-best-constant",
                    help="the best-constant reference's training run (training/configs/best_constant.json)")
    ap.add_argument("--evaluation-only", action="store_true",
                    help="keep the shipped record's training fields, make its suite fields anew (no --train needed)")
    args = ap.parse_args(argv)
    try:
        if args.evaluation_only:
            rec = reevaluate(Path(args.learned), Path(args.learned_train), Path(args.robustness), Path(args.learned_large))
        else:
            rec = ship(Path(args.train), Path(args.best_constant), Path(args.learned), Path(args.learned_train),
                       Path(args.robustness), Path(args.learned_large))
    except GrlsnamInputError as exc:
        print(f"python -m eval.studies.ship_checkpoint: error: {exc}", file=sys.stderr)
        return 2
    done = "rewrote the evaluation fields of" if args.evaluation_only else "shipped"
    print(f"{done} {SHIPPED.with_suffix('.json') if args.evaluation_only else SHIPPED} "
          f"(default for eval: {rec['default_for_eval']})")
    if rec["why_not_default"]:
        print(rec["why_not_default"])
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
