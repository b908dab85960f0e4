"""``grlsnam scene show | generate | dungeon``: draw, generate or convert scenes."""

from __future__ import annotations

from pathlib import Path

from ..errors import GrlsnamInputError, check_output_file
from .common import check_number, check_out_image, load_any_scene, warn_no_feasible_path


def cmd_scene_show(args) -> int:
    from ..world.grid_path import feasible_path
    from ..viz.render import scene_figure

    check_number("--resolution", args.resolution, 0.005, 1.0)
    check_out_image("--out", args.out)
    scene = load_any_scene(args.file, args.resolution)
    path = None
    if args.path:
        scene.grid_shape(args.resolution)  # refuses a path grid that would not fit before allocating it
        p = feasible_path(scene, scene.robot.r_min, args.resolution)
        path = None if p is None else p.points
        if p is None:
            warn_no_feasible_path(scene, args.resolution)
    out = scene_figure(scene, args.out, path=path)
    print(f"wrote {out}" + (" (no path drawn: none exists)" if args.path and path is None else ""))
    return 0


def cmd_scene_generate(args) -> int:
    from ..world.families import FAMILIES
    from ..world.generators import generate

    config = None
    if args.family:
        if args.family not in FAMILIES:
            raise GrlsnamInputError("--family", args.family, f"unknown family; choose from {sorted(FAMILIES)}")
        config = FAMILIES[args.family]["configs"].get(args.generator)
    check_output_file("--out", args.out)
    scene = generate(args.generator, args.seed, config)
    out = scene.save(args.out)
    print(f"wrote {out} ({len(scene.obstacles)} obstacles, feasible path {scene.meta['feasible_length']:.2f} m)")
    return 0


def cmd_scene_dungeon(args) -> int:
    from ..world.dungeon import load_dungeon

    check_number("--resolution", args.resolution, 0.005, 1.0)
    out_json = Path(args.out)
    if out_json.suffix.lower() != ".json":
        raise GrlsnamInputError("--out", args.out, "the scene is JSON: give a .json path (its raster goes beside it)")
    if out_json.with_suffix(".png").resolve() == Path(args.map).resolve():
        raise GrlsnamInputError("--out", args.out, "would overwrite the map itself with its raster")
    check_output_file("--out", out_json)
    scene = load_dungeon(args.map, args.resolution)
    out = scene.save(args.out)
    print(f"wrote {out} and {Path(out).with_suffix('.png')}")
    return 0


def add_parser(sub):
    from ..world.generators import GENERATORS

    scene = sub.add_parser("scene", help="draw, generate or convert scenes")
    ssub = scene.add_subparsers(dest="scene_command", required=True)
    p = ssub.add_parser("show", help="draw a scene JSON or dungeon PNG")
    p.add_argument("file", help="scene JSON or dungeon map PNG")
    p.add_argument("--out", required=True, help="image file (.png, .jpg, .pdf, .svg)")
    p.add_argument("--resolution", type=float, default=0.05,
                   help="m/px for dungeon PNGs and the path grid, in [0.005, 1] (default: %(default)s)")
    p.add_argument("--path", action="store_true", help="draw the shortest feasible path at minimum scale")
    p.set_defaults(func=cmd_scene_show)
    p = ssub.add_parser("generate", help="write a procedurally generated scene")
    p.add_argument("--generator", required=True, choices=list(GENERATORS), help="scene generator")
    p.add_argument("--seed", type=int, required=True, help="generator seed, >= 0 (same seed, same scene)")
    p.add_argument("--family", help="use a family's generator settings (train, test-id, test-ood)")
    p.add_argument("--out", required=True, help="scene JSON file to write")
    p.set_defaults(func=cmd_scene_generate)
    p = ssub.add_parser("dungeon", help="convert a dungeon map PNG to a scene JSON")
    p.add_argument("map", help="dungeon map PNG (grey walls, yellow start, red target)")
    p.add_argument("--out", required=True, help="scene JSON file to write (its raster goes beside it as .png)")
    p.add_argument("--resolution", type=float, default=0.05, help="m per pixel, in [0.005, 1] (default: %(default)s)")
    p.set_defaults(func=cmd_scene_dungeon)
