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
    from ..navigation.meta_policy import ConstantMetaPolicy

    if value in (None, "constant"):
        return ConstantMetaPolicy()
    if value == "learned":
        from ..learning.meta_policy_net import default_checkpoint

        value = str(default_checkpoint())
    if Path(value).is_file():
        from ..learning.meta_policy_net import LearnedMetaPolicy, load_checkpoint

        net, _ = load_checkpoint(value)
        return LearnedMetaPolicy(net, name=Path(value).stem)
    raise GrlsnamInputError("--meta-policy", value, "neither 'constant', 'learned' nor an existing checkpoint file")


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
