"""Helpers every command shares: number and output checks, the scene and meta-policy options."""

from __future__ import annotations

from pathlib import Path

from ..errors import GrlsnamInputError, check_output_file, is_number

IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".pdf", ".svg")


def check_number(field: str, value, lo=None, hi=None, integer=False):
    """One-line error unless ``value`` is finite (an integer if asked) and within [lo, hi]."""
    if value is None:
        return
    if not is_number(value) or (integer and int(value) != value):
        raise GrlsnamInputError(field, value, "must be a finite " + ("integer" if integer else "number"))
    if (lo is not None and value < lo) or (hi is not None and value > hi):
        raise GrlsnamInputError(field, value, f"must be in [{lo}, {hi}]" if hi is not None else f"must be >= {lo}")


def check_out_image(field: str, path) -> Path:
    p = Path(path)
    if p.suffix.lower() not in IMAGE_SUFFIXES:
        raise GrlsnamInputError(field, str(path), f"needs an image extension ({', '.join(IMAGE_SUFFIXES)})")
    return check_output_file(field, p)


def load_any_scene(path: str, resolution: float):
    from ..world.dungeon import load_dungeon
    from ..world.scene import load_scene

    if path.lower().endswith(".png"):
        return load_dungeon(path, resolution)
    return load_scene(path)


def scene_from_args(args):
    from ..world.dungeon import load_dungeon
    from ..world.generators import generate
    from ..world.scene import load_scene

    chosen = [x for x in (args.scene, args.generator, args.dungeon) if x]
    if len(chosen) != 1:
        raise GrlsnamInputError("scene", chosen or None, "give exactly one of --scene, --generator, --dungeon")
    if args.resolution is not None and not args.dungeon:
        raise GrlsnamInputError("--resolution", args.resolution, "is the m/px of a --dungeon map; other scenes have their own")
    if args.scene:
        return load_scene(args.scene)
    if args.dungeon:
        check_number("--resolution", args.resolution, 0.005, 1.0)
        return load_dungeon(args.dungeon, 0.05 if args.resolution is None else args.resolution, field="--dungeon")
    if args.seed_scene is None:
        raise GrlsnamInputError("--seed", None, "--generator needs --seed N")
    return generate(args.generator, args.seed_scene)


def meta_policy_from_arg(value):
    """The meta-policy ``--meta-policy`` names: constant (the default), learned, best-constant or a checkpoint file."""
    from ..learning.choice import load_meta_policy, meta_policy_path

    return load_meta_policy(meta_policy_path("constant" if value is None else value, "--meta-policy"))


def add_scene_args(p):
    from ..world.generators import GENERATORS

    p.add_argument("--scene", help="scene JSON")
    p.add_argument("--generator", choices=list(GENERATORS), help="scene generator (with --seed)")
    p.add_argument("--seed", dest="seed_scene", type=int, help="generator seed (with --generator)")
    p.add_argument("--dungeon", help="dungeon map PNG")
    p.add_argument("--resolution", type=float, help="m/px of the --dungeon map, in [0.005, 1] (default: 0.05)")


def add_device(p):
    p.add_argument("--device", default=None,
                   help="Warp device for the physics: cpu (default), cuda or cuda:N (grlsnam.device)")


def warn_no_feasible_path(scene, resolution: float | None = None):
    """One warning line on stderr: no path from start to goal for the ring at its minimum scale."""
    import sys

    r = scene.robot
    print(f"grlsnam: warning: scene {scene.name!r} has no feasible path for the ring at its minimum scale "
          f"(radius r_min = {r.r_min:.3f} m, diameter {2 * r.r_min:.3f} m"
          f"{'' if resolution is None else f', on a {resolution} m grid'}): some gap on "
          "every route is narrower; an episode there cannot succeed", file=sys.stderr)
