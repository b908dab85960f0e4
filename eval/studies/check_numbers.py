"""Rerun the quick documented numbers and report any that falls outside its documented 95 % interval.

    python -m eval.studies.check_numbers [--registry docs/numbers.json] [--suite NAME ...] [--out results/check]
                                 [--results NAME=DIR ...] [--resume] [--list] [--rebaseline]
    python -m eval.studies.check_numbers --add ID --doc FILE --suite NAME --results NAME=DIR
                                 --method M [--split all] [--perturbation P] --metric COLUMN [--digits 2]

Every rate and mean the docs quote from an evaluation suite is an entry of ``docs/numbers.json``
(format ``grlsnam-numbers/1``): the doc and the exact text it prints (value and interval), the
suite, the (split, method, perturbation) group and the metric (a ``summary.csv`` column of
``grlsnam.navigation.metrics.SUMMARY_METRICS``), the documented value and its 95 % interval (Wilson
for a rate, percentile bootstrap for a mean: ``eval.intervals``). This command runs each quick suite
afresh (``grlsnam eval --suite NAME --out OUT/NAME``; ``--results NAME=DIR`` reads a run you already
have instead), recomputes every entry of it from the new episodes and prints one line per entry:
inside its interval, or outside. A run on another machine (other rounding, so other chaotic endings)
should land inside; the exit code is 1 if any entry does not. ``tests/test_numbers.py`` checks that
each entry's text is in its doc, so the docs and this registry cannot drift apart. ``--add``
registers a new number from a run: it prints the text to put in the doc and appends the entry.
``--rebaseline`` (after a change of behaviour, accepted as one) gives every entry of the chosen
suites its rerun value and interval and rewrites its text in its doc (entries sharing a text are
matched to its occurrences in registry order; what cannot be placed is listed, exit 1).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from grlsnam import jsonio
from grlsnam.errors import GrlsnamInputError
from grlsnam.navigation import metrics as registry

from ..intervals import fmt_interval, measure

FORMAT = "grlsnam-numbers/1"
ROOT = Path(__file__).resolve().parents[2]
REGISTRY = ROOT / "docs" / "numbers.json"
ENTRY_FIELDS = ("id", "doc", "text", "suite", "method", "split", "perturbation", "metric", "value", "interval", "digits")


def load_registry(path=REGISTRY) -> dict:
    """The registry, checked: its format, each suite's command, each entry's fields and metric."""
    path = Path(path)
    try:
        reg = json.loads(path.read_text())
    except (OSError, ValueError) as e:
        raise GrlsnamInputError("--registry", str(path), f"cannot be read as JSON ({e.__class__.__name__})") from None
    if not isinstance(reg, dict) or reg.get("format") != FORMAT:
        raise GrlsnamInputError("--registry", str(path), f"needs \"format\": \"{FORMAT}\"")
    return load_registry_entries(reg)


def write_registry(path, reg: dict):
    """The registry with one entry a line (a diff shows which numbers changed), atomically."""
    head = {k: v for k, v in reg.items() if k != "numbers"}
    body = jsonio.dumps(head, indent=1)[:-2] + ',\n "numbers": [\n'
    body += ",\n".join("  " + jsonio.dumps(e, ensure_ascii=False) for e in reg["numbers"]) + "\n ]\n}"
    json.loads(body)   # what is written parses back
    jsonio.write_text(path, body + "\n")


def load_registry_entries(reg: dict) -> dict:
    """Each entry's fields, metric, suite and value within its interval, checked."""
    columns = {m.column for m in registry.SUMMARY_METRICS}
    suites = reg.get("suites", {})
    for i, e in enumerate(reg.get("numbers", [])):
        missing = [f for f in ENTRY_FIELDS if f not in e]
        if missing:
            raise GrlsnamInputError(f"numbers[{i}]", e.get("id", "?"), f"misses {missing}")
        if e["metric"] not in columns:
            raise GrlsnamInputError(f"numbers[{i}].metric", e["metric"], f"not a summary column {sorted(columns)}")
        if e["suite"] not in suites:
            raise GrlsnamInputError(f"numbers[{i}].suite", e["suite"], "not in the registry's suites")
        lo, hi = e["interval"]
        if not lo <= e["value"] <= hi:
            raise GrlsnamInputError(f"numbers[{i}].value", e["value"], f"outside its own interval [{lo}, {hi}]")
    return reg


def entry_text(value, interval, digits: int) -> str:
    """The text a doc prints for an entry: ``0.93 [0.78, 0.98]``."""
    return fmt_interval(value, interval, digits)


def rounded(value, interval, digits: int):
    """An entry's value and interval at its printed digits (what the registry stores)."""
    return round(value, digits), [round(interval[0], digits), round(interval[1], digits)]


def check(entries: list[dict], records_by_suite: dict) -> list[dict]:
    """Each entry recomputed from its suite's new records: its new value, and whether that falls
    inside the documented interval."""
    rows = []
    for e in entries:
        recs = records_by_suite.get(e["suite"])
        if recs is None:
            continue
        value, interval = measure(recs, e["split"], e["method"], e["perturbation"], e["metric"])
        lo, hi = e["interval"]
        # the documented bounds are rounded to the printed digits: compare at that precision
        tol = 0.5 * 10 ** -e["digits"]
        ok = value is not None and lo - tol <= value <= hi + tol
        rows.append({"id": e["id"], "documented": e["text"], "rerun": entry_text(value, interval, e["digits"]),
                     "inside": bool(ok)})
    return rows


def _add(reg: dict, args) -> int:
    """``--add``: measure each (method, metric) of a given run, append the entries, print their text
    (one cell; several: a markdown table, a row per method and a column per metric). With several,
    an entry's id is ``ID.method.metric``."""
    for flag in ("doc", "method", "metric"):
        if getattr(args, flag) is None:
            raise GrlsnamInputError(f"--{flag}", None, "is needed with --add")
    if len(args.suite or []) != 1 or len(args.results) != 1:
        raise GrlsnamInputError("--add", args.add, "needs one --suite and one --results NAME=DIR")
    suite = args.suite[0]
    name, _, folder = args.results[0].partition("=")
    if suite not in reg["suites"] or name != suite:
        raise GrlsnamInputError("--suite", suite, f"must be a registry suite ({sorted(reg['suites'])}) and match --results")
    if not (ROOT / args.doc).is_file():
        raise GrlsnamInputError("--doc", args.doc, "no such file under the project root")
    records = _read_records(Path(folder))
    methods, metrics = args.method.split(","), args.metric.split(",")
    digits = args.digits.split(",")
    if len(digits) not in (1, len(metrics)) or not all(d.isdigit() for d in digits):
        raise GrlsnamInputError("--digits", args.digits, "must be one integer or one per metric")
    digits = [int(d) for d in digits] * (len(metrics) if len(digits) == 1 else 1)
    single = len(methods) == 1 and len(metrics) == 1
    known = {e["id"] for e in reg["numbers"]}
    rows = []
    for method in methods:
        cells = []
        for metric, nd in zip(metrics, digits):
            eid = args.add if single else f"{args.add}.{method}.{metric}"
            if eid in known:
                raise GrlsnamInputError("--add", eid, "is registered already")
            value, interval = measure(records, args.split, method, args.perturbation, metric)
            if value is None:
                cells.append("—")
                continue
            v, iv = rounded(value, interval, nd)
            entry = {"id": eid, "doc": args.doc, "text": "", "suite": suite, "method": method, "split": args.split,
                     "perturbation": args.perturbation, "metric": metric, "value": v, "interval": iv, "digits": nd}
            entry["text"] = entry_text(entry["value"], entry["interval"], nd)
            reg["numbers"].append(entry)
            cells.append(entry["text"])
        rows.append(cells)
    load_registry_entries(reg)
    write_registry(args.registry, reg)
    if single:
        print(rows[0][0])
    else:
        print("| method | " + " | ".join(metrics) + " |\n|---|" + "---|" * len(metrics))
        for method, cells in zip(methods, rows):
            print(f"| {method} | " + " | ".join(cells) + " |")
    return 0


def rebaseline(reg: dict, entries: list[dict], records_by_suite: dict, root: Path = ROOT) -> list[str]:
    """``--rebaseline``: every entry of the rerun suites takes its new value, interval and text, and
    its doc's old text is replaced by the new one. Where several entries print the same old text,
    the doc's occurrences are given to them in registry order (entries are registered in the order
    their tables print them); that needs the doc to print the text exactly once per entry. Otherwise
    (prose quoting a table's number, or an entry of a suite not rerun sharing the text) the entries
    keep their old values; the returned (entry ids, why) pairs name them, to edit by hand."""
    new = {}
    for e in entries:
        recs = records_by_suite.get(e["suite"])
        if recs is None:
            continue
        value, interval = measure(recs, e["split"], e["method"], e["perturbation"], e["metric"])
        new[e["id"]] = None if value is None else rounded(value, interval, e["digits"])
    problems = []
    docs = dict.fromkeys(e["doc"] for e in entries if e["id"] in new)
    for doc in docs:
        path = root / doc
        text = path.read_text()
        groups = {}
        for e in reg["numbers"]:
            if e["doc"] == doc:
                groups.setdefault(e["text"], []).append(e)
        spans = []
        for old, group in groups.items():
            if not any(e["id"] in new for e in group):
                continue
            at = [i for i in range(len(text)) if text.startswith(old, i)]
            missing = [e["id"] for e in group if e["id"] not in new or new[e["id"]] is None]
            if missing or len(at) != len(group):
                why = (f"not rerun or no value: {', '.join(missing)}" if missing else
                       f"'{old}' is printed {len(at)} times in {doc} for {len(group)} entries")
                problems.append(([e["id"] for e in group], f"{why}; edit it by hand"))
                continue
            for pos, e in zip(at, group):
                e["value"], e["interval"] = new[e["id"]]
                e["text"] = entry_text(e["value"], e["interval"], e["digits"])
                spans.append((pos, pos + len(old), e["text"]))
        spans.sort()
        if any(a[1] > b[0] for a, b in zip(spans, spans[1:])):
            raise GrlsnamInputError("--rebaseline", doc, "two registered texts overlap in the doc")
        for start, end, t in reversed(spans):
            text = text[:start] + t + text[end:]
        if spans:
            jsonio.write_text(path, text)
    load_registry_entries(reg)
    return problems


def _read_records(folder: Path) -> list[dict]:
    path = folder / "episodes.jsonl"
    if not path.is_file():
        raise GrlsnamInputError("--results", str(folder), "has no episodes.jsonl")
    try:
        return [json.loads(line) for line in path.read_text().splitlines() if line.strip()]
    except ValueError as e:
        raise GrlsnamInputError("--results", str(path), f"is not JSON lines ({e.__class__.__name__})") from None


def main(argv=None) -> int:
    from grlsnam.invocation import doc_summary

    ap = argparse.ArgumentParser(prog="python -m eval.studies.check_numbers", description=doc_summary(__doc__))
    ap.add_argument("--registry", default=str(REGISTRY), help="the documented numbers (default docs/numbers.json)")
    ap.add_argument("--suite", nargs="*", default=None, help="only these suites (default: every quick one)")
    ap.add_argument("--out", default="results/check", help="where the reruns go, one folder per suite")
    ap.add_argument("--results", nargs="*", default=[], metavar="NAME=DIR",
                    help="read suite NAME's episodes from DIR instead of running it")
    ap.add_argument("--resume", action="store_true", help="continue reruns an earlier check left unfinished")
    ap.add_argument("--list", action="store_true", help="list the entries and their suites, run nothing")
    ap.add_argument("--json", default=None, help="also write the rows to this JSON file")
    ap.add_argument("--rebaseline", action="store_true",
                    help="after a change of behaviour: every entry of these suites takes its rerun value, and its "
                    "doc's text is rewritten (a re-baseline; read the docs' prose afterwards)")
    ap.add_argument("--add", default=None, metavar="ID", help="register a number from --results under this id")
    ap.add_argument("--doc", default=None, help="with --add: the doc that prints it (relative to the project root)")
    ap.add_argument("--method", default=None, help="with --add: the method's name in the suite")
    ap.add_argument("--split", default="all", help="with --add: a split's name, or all (default)")
    ap.add_argument("--perturbation", default=None, help="with --add: a level's name (default: the suite's first)")
    ap.add_argument("--metric", default=None, help="with --add: a summary.csv column, e.g. success_rate, spl_all")
    ap.add_argument("--digits", default="2", help="with --add: decimals printed, one for all or one per metric "
                    "(comma-separated; default 2)")
    args = ap.parse_args(argv)
    try:
        reg = load_registry(args.registry)
        if args.add is not None:
            return _add(reg, args)
        given = {}
        for item in args.results:
            name, sep, folder = item.partition("=")
            if not sep or name not in reg["suites"]:
                raise GrlsnamInputError("--results", item, f"must be NAME=DIR with NAME in {sorted(reg['suites'])}")
            given[name] = Path(folder)
        quick = [n for n, s in reg["suites"].items() if s.get("quick")]
        names = args.suite if args.suite is not None else quick
        for n in names:
            if n not in reg["suites"]:
                raise GrlsnamInputError("--suite", n, f"not in the registry; choose from {sorted(reg['suites'])}")
        entries = [e for e in reg["numbers"] if e["suite"] in names]
        if args.list:
            for e in entries:
                print(f"{e['id']}: {e['doc']} '{e['text']}' <- {reg['suites'][e['suite']]['command']}")
            return 0
        records = {}
        for n in names:
            if n in given:
                records[n] = _read_records(given[n])
                continue
            from ..evaluate import build_suite, run_eval

            out = Path(args.out) / n
            print(f"rerunning {reg['suites'][n]['command']} -> {out}", file=sys.stderr)
            run_eval(build_suite(reg["suites"][n].get("suite", n)), out, resume=args.resume, figures_too=False,
                     command=f"python -m eval.studies.check_numbers (suite {n})")
            records[n] = _read_records(out)
    except GrlsnamInputError as e:
        print(f"python -m eval.studies.check_numbers: {e}", file=sys.stderr)
        return 2
    rows = check(entries, records)
    if args.rebaseline:
        try:
            problems = rebaseline(reg, entries, records)
        except GrlsnamInputError as e:
            print(f"python -m eval.studies.check_numbers: {e}", file=sys.stderr)
            return 2
        write_registry(args.registry, reg)
        left = sum(len(ids) for ids, _ in problems)
        moved = sum(not r["inside"] for r in rows)
        print(f"re-baselined {len(rows) - left} of {len(rows)} entries ({moved} had moved outside their "
              "intervals)" + "".join(f"\n  not placed: {', '.join(ids)}: {why}" for ids, why in problems))
        return 1 if problems else 0
    w = max([len(r["id"]) for r in rows] + [2])
    for r in rows:
        print(f"{r['id']:<{w}}  documented {r['documented']:<24} rerun {r['rerun']:<24} "
              f"{'inside' if r['inside'] else 'OUTSIDE'}")
    bad = [r for r in rows if not r["inside"]]
    print(f"{len(rows) - len(bad)} of {len(rows)} documented numbers inside their intervals"
          + (f"; outside: {', '.join(r['id'] for r in bad)}" if bad else ""))
    if args.json:
        jsonio.write(args.json, {"rows": rows})
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
