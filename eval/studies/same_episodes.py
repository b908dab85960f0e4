"""Whether two evaluation runs hold the same episodes, field for field, wall-clock fields aside:
the check that a change of structure changed no behaviour (the same suite run before and after).

    python -m eval.studies.same_episodes RUN_A RUN_B [--ignore wall_s ...]

RUN_A and RUN_B are ``grlsnam eval`` output folders (or ``episodes.jsonl`` files). Prints the
episodes of each, the keys only one holds, and every field that differs with how many episodes it
differs in; exit 0 when they are the same, 1 when not, 2 on bad input.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from grlsnam.errors import GrlsnamInputError
from grlsnam.invocation import doc_summary

WALL_CLOCK = ("wall_s",)   # the record's only field measured by the clock (eval.runner._finish)


def read_episodes(path, field: str) -> dict:
    """{key: record} of a run folder's ``episodes.jsonl`` (or of that file)."""
    p = Path(path)
    p = p / "episodes.jsonl" if p.is_dir() else p
    if not p.is_file():
        raise GrlsnamInputError(field, str(path), "neither a run folder with episodes.jsonl nor an episodes file")
    out = {}
    for n, line in enumerate(p.read_text().splitlines(), 1):
        if line.strip():
            try:
                rec = json.loads(line)
            except json.JSONDecodeError:
                raise GrlsnamInputError(f"{field} line {n}", str(p), "is not a JSON line") from None
            out[rec.get("key", f"line {n}")] = rec
    return out


def compare(a: dict, b: dict, ignore=WALL_CLOCK) -> dict:
    """{"only_a": keys, "only_b": keys, "fields": {field: [keys whose records differ in it]}}."""
    fields: dict = {}
    for key in sorted(set(a) & set(b)):
        for f in sorted(set(a[key]) | set(b[key])):
            if f not in ignore and a[key].get(f, "<absent>") != b[key].get(f, "<absent>"):
                fields.setdefault(f, []).append(key)
    return {"only_a": sorted(set(a) - set(b)), "only_b": sorted(set(b) - set(a)), "fields": fields}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m eval.studies.same_episodes", description=doc_summary(__doc__))
    ap.add_argument("run_a", help="a grlsnam eval output folder (or its episodes.jsonl)")
    ap.add_argument("run_b", help="the other one")
    ap.add_argument("--ignore", nargs="*", default=list(WALL_CLOCK), help="fields left out (default: %(default)s)")
    args = ap.parse_args(argv)
    try:
        a, b = read_episodes(args.run_a, "run_a"), read_episodes(args.run_b, "run_b")
    except GrlsnamInputError as exc:
        print(f"eval.studies.same_episodes: error: {exc}", file=sys.stderr)
        return 2
    d = compare(a, b, tuple(args.ignore))
    print(f"{len(a)} episodes in {args.run_a}, {len(b)} in {args.run_b}")
    for side in ("only_a", "only_b"):
        if d[side]:
            print(f"{len(d[side])} keys only in {args.run_a if side == 'only_a' else args.run_b}, e.g. {d[side][0]}")
    for f, keys in d["fields"].items():
        print(f"field {f!r} differs in {len(keys)} episodes, e.g. {keys[0]}")
    same = not (d["only_a"] or d["only_b"] or d["fields"])
    print("the same episodes, field for field" + (f" ({', '.join(args.ignore)} aside)" if args.ignore else "")
          if same else "the runs differ")
    return 0 if same else 1


if __name__ == "__main__":
    sys.exit(main())
