"""``grlsnam gradcheck``: tape gradients against finite differences (float64)."""

from __future__ import annotations

import json


def cmd_gradcheck(args) -> int:
    from ..physics import gradcheck

    results = gradcheck.run_all()
    if args.json:
        print(json.dumps([r.as_dict() for r in results], indent=1))
    else:
        print(gradcheck.format_table(results))
    return 0 if all(r.passed for r in results) else 1


def add_parser(sub):
    p = sub.add_parser("gradcheck", help="tape gradients against finite differences (float64)")
    p.add_argument("--json", action="store_true", help="print the rows as JSON instead of a table")
    p.set_defaults(func=cmd_gradcheck)
