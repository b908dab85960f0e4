"""``grlsnam gradcheck``: tape gradients against central finite differences of the float64 build
(the float64 tape by default; ``--dtype float32|both``), a legend, the table and a summary line."""

from __future__ import annotations

import json


def cmd_gradcheck(args) -> int:
    from ..physics import gradcheck
    from .common import check_number

    check_number("--steps", args.steps, 1, gradcheck.MAX_STEPS, integer=True)
    results = gradcheck.run_all(gradcheck.DTYPE_CHOICES[args.dtype], args.steps)
    if args.json:
        print(json.dumps([r.as_dict() for r in results], indent=1))
    else:
        print(gradcheck.LEGEND)
        print()
        print(gradcheck.format_table(results))
        print(gradcheck.format_summary(results))
    return 0 if all(r.passed for r in results) else 1


def add_parser(sub):
    from ..physics import gradcheck

    tol = gradcheck.TOLERANCES
    p = sub.add_parser("gradcheck", help="tape gradients against finite differences (float64; --dtype float32|both)",
                       description="Every energy, force, force Jacobian and a T-step rollout: the tape gradient "
                                   "against central finite differences of the float64 build. Exit code 1 if any "
                                   "check fails. docs/gradients.md explains the columns.")
    p.add_argument("--json", action="store_true",
                   help="print the rows as JSON instead of the legend, table and summary")
    p.add_argument("--dtype", choices=list(gradcheck.DTYPE_CHOICES), default="float64",
                   help="the build whose tape gradients are checked: float64 (default; tolerance "
                        f"{tol['float64']['energy']:.0e}, rollout {tol['float64']['rollout']:.0e}), float32 (tolerance "
                        f"{tol['float32']['energy']:.0e}, rollout {tol['float32']['rollout']:.0e}) or both")
    p.add_argument("--steps", type=int, default=gradcheck.DEFAULT_STEPS,
                   help=f"steps of the rollout check, in [1, {gradcheck.MAX_STEPS}] (default: %(default)s)")
    p.set_defaults(func=cmd_gradcheck)
