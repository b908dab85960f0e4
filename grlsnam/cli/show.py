"""``grlsnam show RESULTS --scene S --method M``: one episode of a ``grlsnam eval`` output folder,
any method, as a GIF (the true map, the belief map as it grew, the sensing window, the ring or the
robot's disc, stage exits, a time stamp; real time unless ``--speed``) or, with ``--out F.png``, a
still summary of the whole episode."""

from __future__ import annotations

from pathlib import Path

from ..errors import GrlsnamInputError, check_output_file
from .common import check_number

SUFFIXES = (".gif", ".png")


def cmd_show(args) -> int:
    from eval.html_report import RunFolder, robot_of
    from eval.runner import trace_name

    from ..viz.render_nav import rollout_figure, rollout_gif

    check_number("--trial", args.trial, 0, None, integer=True)
    check_number("--speed", args.speed, 1e-3, 1000)
    run = RunFolder(args.results)
    rec = run.find(args.scene, args.method, int(args.trial), args.split, args.perturbation)
    out = Path(args.out) if args.out else run.path / "show" / f"{trace_name(rec['key'].rsplit('|', 1)[0])}.gif"
    if out.suffix.lower() not in SUFFIXES:
        raise GrlsnamInputError("--out", str(out), f"must end in {' or '.join(SUFFIXES)} (an animation or a still)")
    if out.suffix.lower() == ".png" and args.speed is not None:
        raise GrlsnamInputError("--speed", args.speed, "applies to an animation (--out F.gif), not to a still")
    check_output_file("--out", out)
    scene = run.scene_of(rec)
    ep = run.episode(rec)
    if out.suffix.lower() == ".png":
        rollout_figure(scene, ep, out, robot=robot_of(rec))
    else:
        rollout_gif(scene, ep, out, speed=args.speed or 1.0, robot=robot_of(rec))
    print(f"wrote {out} ({rec['method']} on {rec['scene']}, trial {rec['trial']}: {rec['termination']} after "
          f"{rec['steps']} steps)")
    return 0


def add_parser(sub):
    p = sub.add_parser("show", help="one episode of an evaluation (any method) as a GIF or a still",
                       description=" ".join(__doc__.split("\n\n")[0].replace("``", "").split()))
    p.add_argument("results", metavar="RESULTS", help="a grlsnam eval output folder (its episodes.jsonl, traces/)")
    p.add_argument("--scene", required=True, help="the scene's name (episodes.jsonl's \"scene\")")
    p.add_argument("--method", required=True, help="the method's name in the run (a suite entry's name)")
    p.add_argument("--trial", type=int, default=0, help="the trial (default: %(default)s)")
    p.add_argument("--split", help="the split, when the scene is in several")
    p.add_argument("--perturbation", help="the perturbation level (default: the run's first, nominal)")
    p.add_argument("--out", help="F.gif (an animation) or F.png (a still summary); default: RESULTS/show/<episode>.gif")
    p.add_argument("--speed", type=float, default=None,
                   help="play the GIF at this many times real time (default: 1, real time)")
    p.set_defaults(func=cmd_show)
