"""``grlsnam navigate``: one episode of any registered method on one scene, its record and figures."""

from __future__ import annotations

import json

from .. import jsonio, methods
from ..errors import GrlsnamInputError, check_output_folder
from .common import (add_device, add_scene_args, check_number, meta_policy_from_arg, scene_from_args,
                     warn_no_feasible_path)

# the navigator's switches as flags: flag -> (the method's switch, its value when the flag is given, help)
SWITCH_FLAGS = {
    "--no-adapt": ("adapt", False, "grlsnam ablation: online adaptation off"),
    "--no-port": ("port", False, "grlsnam ablation: port correction off"),
    "--rigid": ("deform", False, "grlsnam ablation: rigid ring (no deformation)"),
    "--fixed-sensor": ("sensor_adapt", False, "grlsnam ablation: sensor adaptation off"),
    "--no-waypoints": ("waypoints", False, "grlsnam ablation: the stage exit itself is the goal (no waypoints)"),
    "--goal-per-sample": ("goal_per_sample", True,
                          "grlsnam: the goal force on every ring sample (Algorithm 1 line 9) instead of on the centre"),
}


def _flag_attr(flag: str) -> str:
    return flag[2:].replace("-", "_")


def robot_kind(method) -> str:
    """What a method's episodes are drawn as: ``"point"`` for the point robot variants (their safety
    margin round the point), else ``"disc"`` (the ring when its outline is logged)."""
    return "point" if getattr(method, "robot", None) == "point" else "disc"


def cmd_navigate(args) -> int:
    from ..navigation.metrics import add_record_metrics
    from ..navigation.sensing import SensingNoise
    from ..viz.episode_view import Timeline
    from ..viz.render_nav import rollout_figure, rollout_gif, trace_figure
    from ..world.any_angle import reference_length

    check_number("--episode-seed", args.seed, 0, 2**31 - 1, integer=True)
    check_number("--t-max", args.t_max, 1, 10**6, integer=True)
    if args.speed is not None and not args.animate:
        raise GrlsnamInputError("--speed", args.speed, "applies to the animation: give --animate too")
    check_number("--speed", args.speed, 1e-3, 1000)
    out = check_output_folder("--out", args.out)  # before the episode, not after it
    method = methods.get(args.method)
    # an option the method does not have would be silently ignored: refused instead
    for flag, (switch, _, _) in SWITCH_FLAGS.items():
        if getattr(args, _flag_attr(flag)) and switch not in method.switches:
            raise GrlsnamInputError(flag, True, f"is not an option of --method {args.method} (a switch of grlsnam's)")
    if args.meta_policy is not None and not method.takes_meta_policy:
        raise GrlsnamInputError("--meta-policy", args.meta_policy, f"is not an option of --method {args.method} (grlsnam's)")
    # a deep-RL method's policy file, checked as a suite's params are (another method takes none)
    params = method.check_params({"checkpoint": args.rl_checkpoint}, "--rl-checkpoint") if args.rl_checkpoint else None
    from eval.suite import check_scene

    scene = check_scene(scene_from_args(args))   # its planning raster must fit: refused before anything is allocated
    settings = methods.EpisodeSettings(
        noise=SensingNoise(args.noise_position, args.noise_radius, args.noise_miss, args.noise_false_positive),
        t_max=args.t_max, progress=not args.quiet, params=params,
        switches={s: v for flag, (s, v, _) in SWITCH_FLAGS.items() if getattr(args, _flag_attr(flag))},
        meta_policy=meta_policy_from_arg(args.meta_policy) if method.takes_meta_policy else None)
    shortest = reference_length(scene)   # None: no route is wide enough for the ring at its minimum scale
    if shortest is None:
        warn_no_feasible_path(scene)
    ep = method.run_one(scene, args.seed, settings)
    # the metrics an evaluation adds to each record (eval.runner._finish): SPL against the
    # shortest feasible path, detour, OMPL smoothness, the authors' definitions
    add_record_metrics(ep, scene, shortest)
    out.mkdir(parents=True, exist_ok=True)
    for stale in ("trace.png", "rollout.gif"):  # an earlier episode's figures must not pass for this one's
        (out / stale).unlink(missing_ok=True)
    jsonio.write(out / "episode.json", ep)
    robot = robot_kind(method)
    tl = Timeline(scene, ep, robot)   # one replay of the episode for the still and the GIF
    wrote = ["episode.json", rollout_figure(scene, ep, out / "rollout.png", robot=robot, timeline=tl).name]
    if "log" in ep:  # the navigator's per-step log (baselines have none)
        wrote.append(trace_figure(ep, out / "trace.png", scene.robot.dt).name)
    if args.animate:  # every method: the ring when its outline is logged, else the disc or point robot
        wrote.append(rollout_gif(scene, ep, out / "rollout.gif", speed=args.speed or 1.0, robot=robot,
                                 timeline=tl).name)
    keys = ("scene", "method", "success", "termination", "steps", "time_s", "path_length", "min_clearance",
            "mean_clearance", "mapping_ratio", "collisions", "smoothness", "spl", "spl_straight", "detour",
            "ompl_smoothness", "reference_length", "min_scale", "paper_success", "paper_spl", "paper_detour",
            "paper_min_clearance", "paper_mapping_ratio")
    print(json.dumps({k: ep[k] for k in keys if k in ep}, indent=1))
    print(f"wrote {', '.join(wrote)} in {out}")
    return 0


def add_parser(sub):
    p = sub.add_parser("navigate", help="one episode on one scene: the GRL-SNAM navigator (Algorithm 3) or any other method")
    add_device(p)
    add_scene_args(p)
    p.add_argument("--out", required=True, help="output folder: episode.json, rollout.png, trace.png (grlsnam), rollout.gif (--animate)")
    p.add_argument("--method", default="grlsnam", choices=list(methods.names()),
                   help="navigator or baseline, any registered method (default: %(default)s)")
    p.add_argument("--meta-policy",
                   help="grlsnam only: 'constant' (E.2, the default), 'learned' (the shipped checkpoint), "
                        "'best-constant' (the shipped context-free reference) or a checkpoint file")
    p.add_argument("--episode-seed", dest="seed", type=int, default=0, help="seed of the sensing noise")
    p.add_argument("--rl-checkpoint", help="a deep-RL method's policy zip (default: the shipped grlsnam/checkpoints/rl/METHOD.zip)")
    p.add_argument("--t-max", type=int, default=None,
                   help="episode length limit in steps of tau = 0.03 s (default: the navigator allows max(2000, 3 x straight distance / (v_min tau)) steps)")
    p.add_argument("--animate", action="store_true",
                   help="also write rollout.gif (any method: the ring, the disc or the point robot, the belief map "
                        "as it grew, the sensing window, stage exits, a time stamp), in real time unless --speed")
    p.add_argument("--speed", type=float, default=None,
                   help="with --animate: play the GIF at this many times real time (default: 1, real time)")
    for flag, (_, _, text) in SWITCH_FLAGS.items():
        p.add_argument(flag, action="store_true", help=text)
    p.add_argument("--noise-position", type=float, default=0.0,
                   help="sensing noise: std (m) of a sensed obstacle's centre, >= 0 (default: 0)")
    p.add_argument("--noise-radius", type=float, default=0.0,
                   help="sensing noise: relative radius error e, a sensed radius is r (1 + U(-e, e)), >= 0 (default: 0)")
    p.add_argument("--noise-miss", type=float, default=0.0,
                   help="sensing noise: probability in [0, 1] that an obstacle in range is missed by a query (default: 0)")
    p.add_argument("--noise-false-positive", type=float, default=0.0,
                   help="sensing noise: expected phantom circles per sensing query, >= 0 (default: 0)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=cmd_navigate)
