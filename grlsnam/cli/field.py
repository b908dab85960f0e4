"""``grlsnam field``: the goal, barrier and composed force fields (Fig. 4)."""

from __future__ import annotations

from ..errors import GrlsnamInputError
from .common import add_scene_args, check_number, check_out_image, scene_from_args


def cmd_field(args) -> int:
    from ..viz.field import field_figure

    check_number("--n", args.n, 2, 400, integer=True)
    check_number("--half", args.half, 0.05, 50.0)
    check_out_image("--out", args.out)
    try:
        at = None if args.at is None else [float(v) for v in args.at]
    except ValueError:
        raise GrlsnamInputError("--at", args.at, "needs two numbers X Y") from None
    for v in at or []:
        check_number("--at", v)
    scene = scene_from_args(args)
    out = field_figure(scene, args.out, center=at, half=args.half, n=args.n)
    print(f"wrote {out}")
    return 0


def add_parser(sub):
    p = sub.add_parser("field", help="Fig. 4: goal, barrier and composed force fields")
    add_scene_args(p)
    p.add_argument("--out", required=True, help="image file (.png, .jpg, .pdf, .svg)")
    p.add_argument("--at", nargs=2, metavar=("X", "Y"), help="grid centre in m (default: the start)")
    p.add_argument("--half", type=float, default=1.5, help="half width of the grid in m, in [0.05, 50] (default: %(default)s)")
    p.add_argument("--n", type=int, default=21, help="grid points per side, in [2, 400] (default: %(default)s)")
    p.set_defaults(func=cmd_field)
