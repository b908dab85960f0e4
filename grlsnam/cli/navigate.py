"""``grlsnam navigate``: one episode of any registered method on one scene, its record and figures."""

from __future__ import annotations

import json

from .. import jsonio, methods
from ..errors import GrlsnamInputError, check_output_folder
from .common import add_device, add_scene_args, check_number, meta_policy_from_arg, scene_from_args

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


def cmd_navigate(args) -> int:
    from ..navigation.sensing import SensingNoise
    from ..viz.render_nav import rollout_figure, rollout_gif, trace_figure

    check_number("--episode-seed", args.seed, 0, 2**31 - 1, integer=True)
    check_number("--t-max", args.t_max, 1, 10**6, integer=True)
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
    ep = method.run_one(scene, args.seed, settings)
    out.mkdir(parents=True, exist_ok=True)
    for stale in ("trace.png", "rollout.gif"):  # an earlier episode's figures must not pass for this one's
        (out / stale).unlink(missing_ok=True)
    jsonio.write(out / "episode.json", ep)
    rollout_figure(scene, ep, out / "rollout.png")
    if "log" in ep:  # the navigator's per-step log (baselines have none)
        trace_figure(ep, out / "trace.png", scene.robot.dt)
    if args.animate and ep.get("rings"):
        rollout_gif(scene, ep, out / "rollout.gif")
    keys = ("scene", "method", "success", "termination", "steps", "path_length", "min_clearance", "mean_clearance",
            "mapping_ratio", "collisions", "smoothness", "spl_straight", "min_scale")
    print(json.dumps({k: ep[k] for k in keys if k in ep}, indent=1))
    print(f"wrote {out / 'episode.json'} and figures in {out}")
    return 0


def add_parser(sub):
    p = sub.add_parser("navigate", help="one episode on one scene: the GRL-SNAM navigator (Algorithm 3) or any other method")
    add_device(p)
    add_scene_args(p)
    p.add_argument("--out", required=True, help="output folder: episode.json, rollout.png, trace.png")
    p.add_argument("--method", default="grlsnam", choices=list(methods.names()),
                   help="navigator or baseline, any registered method (default: %(default)s)")
    p.add_argument("--meta-policy",
                   help="grlsnam only: 'constant' (E.2, the default), 'learned' (the shipped checkpoint) or a "
                        "checkpoint file")
    p.add_argument("--episode-seed", dest="seed", type=int, default=0, help="seed of the sensing noise")
    p.add_argument("--rl-checkpoint", help="a deep-RL method's policy zip (default: the shipped grlsnam/checkpoints/rl/METHOD.zip)")
    p.add_argument("--t-max", type=int, default=None,
                   help="episode length limit in steps of tau = 0.03 s (default: the navigator allows max(2000, 3 x straight distance / (v_min tau)) steps)")
    p.add_argument("--animate", action="store_true", help="also write rollout.gif")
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
