"""``grlsnam demo``: the physics demo (a ring squeezes through a gap narrower than its rest diameter)."""

from __future__ import annotations

import json
from pathlib import Path

from ..errors import check_output_folder


def cmd_demo(args) -> int:
    from ..demo import write_demo

    check_output_folder("--out", args.out)
    summary = write_demo(args.out, steps=args.steps, progress=not args.quiet)
    print(json.dumps(summary, indent=1))
    print(f"wrote {Path(args.out) / 'rollout.png'}, {Path(args.out) / 'trace.png'}, {Path(args.out) / 'demo.json'}")
    return 0


def add_parser(sub):
    p = sub.add_parser("demo", help="physics demo: a ring squeezes through a gap narrower than its rest diameter")
    p.add_argument("--out", default="results/demo", help="output folder (default: %(default)s)")
    p.add_argument("--steps", type=int, default=900, help="integration steps of tau = 0.03 s (default: %(default)s)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=cmd_demo)
