"""Ship a trained meta-policy: write the record ``meta_policy_default.json`` of the checkpoint
``grlsnam/checkpoints/meta_policy_default.pt`` from the files the commands wrote, so that no number
in the record is typed by hand. The order: copy the training run's ``meta_policy.pt`` there, run the
three suites (they evaluate the shipped file), then run this tool.

    python -m eval.studies.ship_checkpoint [--train results/train] [--learned results/learned]
        [--learned-train results/learned-train] [--robustness results/robustness] [--evaluation-only]

It refuses (exit 2) unless the shipped file has the training run's bytes and every episode of the
three suites was run on them (each record's key carries a digest of the checkpoint's bytes).
The record holds the training command, seed, times and data, the teacher against the constant
policy on its windows, the held-out loss, the ``learned`` / ``learned-train`` / ``robustness``
suites' success, SPL and clearance, and whether issue 11's acceptance rule makes the learned policy
the default (both numbers must hold: learned >= constant in success on each split of ``learned``
and strictly better there in SPL over all episodes or in minimum clearance; and >= 87 % at the
robustness suite's severe level under the first-contact rule). ``--evaluation-only`` keeps the
training fields and makes the suite fields anew, for when the navigator changed and the checkpoint
did not.
"""

from __future__ import annotations

import argparse
import csv
import hashlib
import sys
from pathlib import Path

from grlsnam import jsonio
from grlsnam.errors import GrlsnamInputError
from grlsnam.learning.meta_policy_net import load_checkpoint

from ..runner import read_done
from ..suite import jobs, load_suite

ROOT = Path(__file__).resolve().parents[2]
SHIPPED = ROOT / "grlsnam" / "checkpoints" / "meta_policy_default.pt"
TRAIN_COMMAND = "grlsnam train --config training/configs/default.json --out results/train"
SEVERE_TARGET = 0.87


def _sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def check_evaluated(folder: Path, suite_name: str) -> int:
    """The suite's episodes in ``folder`` are exactly this suite's jobs on today's files (the
    shipped checkpoint's bytes among them); returns how many."""
    path = folder / "episodes.jsonl"
    if not path.exists():
        raise GrlsnamInputError("episodes", str(path), f"file not found: run grlsnam eval --suite {suite_name} first")
    want = {j["key"] for j in jobs(load_suite(suite_name))}
    have = set(read_done(path))   # the runner's own reader (a line cut by a kill counts as missing)
    if have != want:
        raise GrlsnamInputError("episodes", str(path), f"not the {suite_name} suite run on the shipped checkpoint "
                                f"({len(want - have)} of its {len(want)} episodes missing or run on other files): "
                                f"rerun grlsnam eval --suite {suite_name}")
    return len(have)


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


def _above(a: dict, b: dict, key: str) -> bool:
    """a's value is strictly above b's (False where either is missing)."""
    x, y = _num(a, key, 12), _num(b, key, 12)
    return x is not None and y is not None and x > y


def acceptance(learned_rows, robustness_rows) -> tuple[bool, list[str]]:
    """Issue 11's rule on the suites' summaries: (holds, the reasons it does not)."""
    short = []
    for split in ("test-id", "test-ood"):
        c, m = _row(learned_rows, split, "grlsnam"), _row(learned_rows, split, "grlsnam-learned")
        if int(m["successes"]) < int(c["successes"]):
            short.append(f"{split}: learned succeeds less often ({_count(m)} against {_count(c)})")
        better = _above(m, c, "spl_all") or _above(m, c, "min_clearance")
        if not better:
            short.append(f"{split}: not strictly better in SPL over all episodes ({_num(m, 'spl_all')} against "
                         f"{_num(c, 'spl_all')}) or minimum clearance ({_num(m, 'min_clearance')} against "
                         f"{_num(c, 'min_clearance')} m)")
    severe = _row(robustness_rows, _only_split(robustness_rows), "grlsnam-learned", "severe")
    rate = int(severe["successes"]) / max(int(severe["episodes"]), 1)   # an error counts as a failure
    if rate < SEVERE_TARGET:
        short.append(f"robustness severe level: learned {severe['successes']}/{severe['episodes']} "
                     f"({100 * rate:.1f} %) against the {100 * SEVERE_TARGET:.0f} % asked")
    return not short, short


def evaluation_part(learned: Path, learned_train: Path, robustness: Path) -> dict:
    """The record's fields that the three suites give: episodes, success, SPL, clearance, the
    robustness levels and the acceptance rule's verdict (each suite checked to be the shipped file's)."""
    episodes = {name: check_evaluated(folder, name) for name, folder in
                (("learned", learned), ("learned-train", learned_train), ("robustness", robustness))}
    lr, lt, rb = _summary(learned), _summary(learned_train), _summary(robustness)
    holds, short = acceptance(lr, rb)
    split_pair = lambda key, fn: {s: {"constant": fn(_row(lr, s, "grlsnam"), key), "learned": fn(_row(lr, s, "grlsnam-learned"), key)}
                                  for s in ("test-id", "test-ood")}

    def level(name, method, contact=False):
        row = _row(rb, _only_split(rb), method + (" (through contact)" if contact else ""), name)
        return _count(row, "contact_events", "contact") if contact else _count(row)

    robust = {"command": f"grlsnam eval --suite robustness --out {robustness.as_posix()}"}
    for name in ("mild", "severe"):
        robust[f"{name}_success"] = {"constant": level(name, "grlsnam"), "learned": level(name, "grlsnam-learned")}
        try:
            robust[f"{name}_success_through_contact"] = {"constant": level(name, "grlsnam", True),
                                                         "learned": level(name, "grlsnam-learned", True)}
        except GrlsnamInputError:
            pass
    return {
        "evaluated_episodes": episodes,
        "evaluation": {
            "command": f"grlsnam eval --suite learned --out {learned.as_posix()}",
            "success": split_pair(None, lambda r, _: _count(r)),
            "spl_all_episodes": split_pair("spl_all", _num),
            "min_clearance_successful": split_pair("min_clearance", _num),
            "held_out_train": {"command": f"grlsnam eval --suite learned-train --out {learned_train.as_posix()}",
                               "success": {"constant": _count(_row(lt, _only_split(lt), "grlsnam")),
                                           "learned": _count(_row(lt, _only_split(lt), "grlsnam-learned"))}},
        },
        "robustness": robust,
        "default_for_eval": holds,
        "why_not_default": None if holds else "issue 11's rule (both acceptance numbers must hold): " + "; ".join(short),
    }


def build_record(train: Path, learned: Path, learned_train: Path, robustness: Path, shipped: Path = SHIPPED) -> dict:
    for f in (train / "meta_policy.pt", train / "train_log.csv", shipped):
        if not f.exists():
            raise GrlsnamInputError("file", str(f), "not found")
    if _sha256(train / "meta_policy.pt") != _sha256(shipped):
        raise GrlsnamInputError("checkpoint", str(shipped), f"is not {train / 'meta_policy.pt'}: copy it there, "
                                "rerun the learned, learned-train and robustness suites, then ship")
    evaluated = evaluation_part(learned, learned_train, robustness)
    _, extra = load_checkpoint(train / "meta_policy.pt")
    with open(train / "train_log.csv", newline="") as fh:
        log = list(csv.DictReader(fh))
    held = {f"step_{int(r['step'])}": round(float(r["val_loss"]), 4) for r in log if r.get("val_loss") not in ("", None)}
    return {
        "checkpoint": SHIPPED.name,
        "command": TRAIN_COMMAND,
        "seed": extra.get("seed"),
        "steps": extra.get("step"),
        "skipped_steps": extra.get("skipped_steps"),
        "wall_s": {"dataset_and_teacher": round(float(extra.get("dataset_wall_s", 0.0)), 1),
                   "training": round(float(extra.get("train_wall_s", 0.0)), 1)},
        "sha256": _sha256(shipped),
        "machine": extra.get("machine"),
        "evaluated_episodes": evaluated.pop("evaluated_episodes"),
        "dataset_windows": extra.get("dataset_windows"),
        "validation_windows": extra.get("validation_windows"),
        "teacher_on_training_windows": extra.get("teacher_on_windows", {}),
        "teacher_on_validation_windows": jsonio.read(train / "validation" / "manifest.json",
                                                     "validation manifest").get("scores_on_windows"),
        "held_out_loss": held,
        **evaluated,
    }


def reevaluate(learned: Path, learned_train: Path, robustness: Path, dest: Path = SHIPPED) -> dict:
    """``--evaluation-only``: the shipped record's suite fields made anew from the three suites (run
    with today's code on the shipped file), its training fields kept as that training run wrote them
    (its ``machine`` field dates it): the suites say how today's navigator runs the same network."""
    record_path = dest.with_suffix(".json")
    record = jsonio.read(record_path, "checkpoint record")
    if record.get("sha256") != _sha256(dest):
        raise GrlsnamInputError("checkpoint", str(dest), f"is not the file {record_path.name} records: ship it with --train")
    record.update(evaluation_part(learned, learned_train, robustness))
    jsonio.write(record_path, record, indent=1)
    return record


def ship(train: Path, learned: Path, learned_train: Path, robustness: Path, dest: Path = SHIPPED) -> dict:
    record = build_record(train, learned, learned_train, robustness, dest)
    load_checkpoint(dest)   # what is shipped loads
    jsonio.write(dest.with_suffix(".json"), record, indent=1)
    return record


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m eval.studies.ship_checkpoint", description=__doc__.split("\n\n")[0])
    ap.add_argument("--train", default="results/train", help="the training run's output folder")
    ap.add_argument("--learned", default="results/learned", help="grlsnam eval --suite learned output")
    ap.add_argument("--learned-train", default="results/learned-train", help="grlsnam eval --suite learned-train output")
    ap.add_argument("--robustness", default="results/robustness", help="grlsnam eval --suite robustness output")
    ap.add_argument("--evaluation-only", action="store_true",
                    help="keep the shipped record's training fields, make its suite fields anew (no --train needed)")
    args = ap.parse_args(argv)
    try:
        if args.evaluation_only:
            rec = reevaluate(Path(args.learned), Path(args.learned_train), Path(args.robustness))
        else:
            rec = ship(Path(args.train), Path(args.learned), Path(args.learned_train), Path(args.robustness))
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
