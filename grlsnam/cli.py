"""The ``grlsnam`` command line.

    grlsnam demo [--out results/demo]                     physics demo (ring through a narrow gap)
    grlsnam scene show FILE --out F.png [--path]          draw a scene (JSON or dungeon PNG)
    grlsnam scene generate --generator NAME --seed N --out F.json [--family F]
    grlsnam scene dungeon MAP.png --out F.json [--resolution 0.05]
    grlsnam navigate (--scene F.json | --generator NAME --seed N | --dungeon F.png) --out DIR [--method NAME]
    grlsnam field (--scene F.json | --generator NAME --seed N | --dungeon F.png) --out F.png
    grlsnam eval [--suite default|FILE] [--scenes A.json ...] [--methods a,b] [--trials N] [--out DIR] [--resume] [--json]
    grlsnam train --config training/configs/default.json [--out DIR] [--resume]
    grlsnam gradcheck [--json]                            tape gradients vs finite differences
    grlsnam bench kernels [--batches ...] [--out F.json]  Warp vs torch kernel timings
    grlsnam bench navigator [--batches 1 16 128]          navigator env-steps per second
    grlsnam bench eval                                    evaluation episodes per minute, 1 and 2 workers

Bad input: one line on stderr and exit code 2, nothing written (a mistyped option also prints the
usage, as argparse does).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from . import jsonio
from .errors import GrlsnamInputError, check_output_file, check_output_folder, is_number
from .invocation import invocation, resume_command

IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".pdf", ".svg")


def doc_summary(doc: str) -> str:
    """The first paragraph of a module docstring as one line: a ``python -m`` tool's ``--help``
    description (its first line alone stops mid-sentence when the sentence wraps)."""
    return " ".join((doc or "").strip().split("\n\n")[0].split())


def _check_number(field: str, value, lo=None, hi=None, integer=False):
    """One-line error unless ``value`` is finite (an integer if asked) and within [lo, hi]."""
    if value is None:
        return
    if not is_number(value) or (integer and int(value) != value):
        raise GrlsnamInputError(field, value, "must be a finite " + ("integer" if integer else "number"))
    if (lo is not None and value < lo) or (hi is not None and value > hi):
        raise GrlsnamInputError(field, value, f"must be in [{lo}, {hi}]" if hi is not None else f"must be >= {lo}")


def _check_out_image(field: str, path) -> Path:
    p = Path(path)
    if p.suffix.lower() not in IMAGE_SUFFIXES:
        raise GrlsnamInputError(field, str(path), f"needs an image extension ({', '.join(IMAGE_SUFFIXES)})")
    return check_output_file(field, p)


def _load_any_scene(path: str, resolution: float):
    from .world.dungeon import load_dungeon
    from .world.scene import load_scene

    if path.lower().endswith(".png"):
        return load_dungeon(path, resolution)
    return load_scene(path)


def cmd_demo(args) -> int:
    from .demo import write_demo

    check_output_folder("--out", args.out)
    summary = write_demo(args.out, steps=args.steps, progress=not args.quiet)
    print(json.dumps(summary, indent=1))
    print(f"wrote {Path(args.out) / 'rollout.png'}, {Path(args.out) / 'trace.png'}, {Path(args.out) / 'demo.json'}")
    return 0


def cmd_scene_show(args) -> int:
    from .world.grid_path import feasible_path
    from .viz.render import scene_figure

    _check_number("--resolution", args.resolution, 0.005, 1.0)
    _check_out_image("--out", args.out)
    scene = _load_any_scene(args.file, args.resolution)
    path = None
    if args.path:
        scene.grid_shape(args.resolution)  # refuses a path grid that would not fit before allocating it
        p = feasible_path(scene, scene.robot.r_min, args.resolution)
        path = None if p is None else p.points
    out = scene_figure(scene, args.out, path=path)
    print(f"wrote {out}")
    return 0


def cmd_scene_generate(args) -> int:
    from .world.families import FAMILIES
    from .world.generators import generate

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
    from .world.dungeon import load_dungeon

    _check_number("--resolution", args.resolution, 0.005, 1.0)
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


def _scene_from_args(args):
    from .world.dungeon import load_dungeon
    from .world.generators import generate
    from .world.scene import load_scene

    chosen = [x for x in (args.scene, args.generator, args.dungeon) if x]
    if len(chosen) != 1:
        raise GrlsnamInputError("scene", chosen or None, "give exactly one of --scene, --generator, --dungeon")
    if args.resolution is not None and not args.dungeon:
        raise GrlsnamInputError("--resolution", args.resolution, "is the m/px of a --dungeon map; other scenes have their own")
    if args.scene:
        return load_scene(args.scene)
    if args.dungeon:
        _check_number("--resolution", args.resolution, 0.005, 1.0)
        return load_dungeon(args.dungeon, 0.05 if args.resolution is None else args.resolution, field="--dungeon")
    if args.seed_scene is None:
        raise GrlsnamInputError("--seed", None, "--generator needs --seed N")
    return generate(args.generator, args.seed_scene)


def _meta_policy(value):
    from .navigation.meta_policy import ConstantMetaPolicy

    if value in (None, "constant"):
        return ConstantMetaPolicy()
    if value == "learned":
        from .learning.meta_policy_net import default_checkpoint

        value = str(default_checkpoint())
    if Path(value).is_file():
        from .learning.meta_policy_net import LearnedMetaPolicy, load_checkpoint

        net, _ = load_checkpoint(value)
        return LearnedMetaPolicy(net, name=Path(value).stem)
    raise GrlsnamInputError("--meta-policy", value, "neither 'constant', 'learned' nor an existing checkpoint file")


def cmd_navigate(args) -> int:
    from .navigation.navigator import NavigatorConfig, navigate
    from .viz.render_nav import rollout_figure, rollout_gif, trace_figure
    from .navigation.sensing import SensingNoise

    _check_number("--episode-seed", args.seed, 0, 2**31 - 1, integer=True)
    _check_number("--t-max", args.t_max, 1, 10**6, integer=True)
    out = check_output_folder("--out", args.out)  # before the episode, not after it
    if args.method != "grlsnam":   # the navigator's own options would be silently ignored by a baseline
        given = [flag for flag, on in (("--meta-policy", args.meta_policy is not None), ("--no-adapt", args.no_adapt),
                                       ("--no-port", args.no_port), ("--rigid", args.rigid),
                                       ("--fixed-sensor", args.fixed_sensor), ("--no-waypoints", args.no_waypoints),
                                       ("--goal-per-sample", args.goal_per_sample)) if on]
        if given:
            raise GrlsnamInputError(given[0], args.meta_policy if given[0] == "--meta-policy" else True,
                                    f"is an option of --method grlsnam, not of --method {args.method}")
    from eval.suite import check_scene

    scene = check_scene(_scene_from_args(args))   # its planning raster must fit: refused before anything is allocated
    meta = _meta_policy(args.meta_policy)
    noise = SensingNoise(args.noise_position, args.noise_radius, args.noise_miss, args.noise_false_positive)
    cfg = NavigatorConfig(t_max=args.t_max, adapt=not args.no_adapt, port=not args.no_port, deform=not args.rigid,
                          sensor_adapt=not args.fixed_sensor, waypoints=not args.no_waypoints,
                          goal_per_sample=args.goal_per_sample, noise=noise)
    if args.method == "grlsnam":
        ep = navigate([scene], cfg, meta, seeds=[args.seed], progress=not args.quiet)[0]
    else:
        from .baselines import run_method
        from .baselines.deep_rl import RL_METHODS
        from .baselines.local import LocalConfig

        params = {"checkpoint": args.rl_checkpoint} if args.rl_checkpoint else None
        if args.rl_checkpoint and args.method not in RL_METHODS:
            raise GrlsnamInputError("--rl-checkpoint", args.rl_checkpoint, f"only for the deep-RL methods {list(RL_METHODS)}")
        ep = run_method(args.method, scene, seed=args.seed, local_config=LocalConfig(t_max=args.t_max, noise=noise),
                        controller_params=params)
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


def cmd_field(args) -> int:
    from .viz.field import field_figure

    _check_number("--n", args.n, 2, 400, integer=True)
    _check_number("--half", args.half, 0.05, 50.0)
    _check_out_image("--out", args.out)
    try:
        at = None if args.at is None else [float(v) for v in args.at]
    except ValueError:
        raise GrlsnamInputError("--at", args.at, "needs two numbers X Y") from None
    for v in at or []:
        _check_number("--at", v)
    scene = _scene_from_args(args)
    out = field_figure(scene, args.out, center=at, half=args.half, n=args.n)
    print(f"wrote {out}")
    return 0


def cmd_bench_navigator(args) -> int:
    from eval import bench_navigator

    if any(b < 1 for b in args.batches):
        raise GrlsnamInputError("--batches", args.batches, "batch sizes must be >= 1")
    if args.repeats < 1 or args.steps < 1:
        raise GrlsnamInputError("--repeats" if args.repeats < 1 else "--steps", min(args.repeats, args.steps), "must be >= 1")
    check_output_file("--out", args.out)
    bench_navigator.run(args.batches, args.steps, args.out, args.repeats, args.frame_rollout)
    print(f"wrote {args.out}")
    return 0


def cmd_train(args) -> int:
    from training.train import TrainInterrupted, load_config, train

    cfg = load_config(args.config)
    out = str(check_output_folder("--out", args.out or "results/train"))
    try:
        summary = train(cfg, out, resume=args.resume, progress=not args.quiet)
    except TrainInterrupted as stop:
        saved = (f"steps 1-{stop.saved} of {stop.total} are saved in {stop.checkpoint} (and its policy in "
                 f"{Path(out) / 'meta_policy.pt'})" if stop.saved else f"no step of {stop.total} is saved yet")
        print(f"grlsnam: interrupted: {saved}; continue with: {resume_command(invocation(args))}", file=sys.stderr)
        return 130
    print(json.dumps(summary, indent=1))
    print(f"wrote {Path(out) / 'meta_policy.pt'} (use: grlsnam navigate --meta-policy {Path(out) / 'meta_policy.pt'})")
    return 0


def cmd_train_rl(args) -> int:
    from training.rl.train_rl import RunInterrupted, default_config, load_config, train_rl

    cfg = load_config(args.config or default_config(args.algo))
    if args.timesteps is not None:
        _check_number("--timesteps", args.timesteps, 1, 10**9, integer=True)
        cfg["total_timesteps"] = args.timesteps
    out = args.out or f"results/rl/{args.algo}-{args.control}"
    try:
        summary = train_rl(args.algo, args.control, cfg, out, resume=args.resume, progress=not args.quiet,
                           command=invocation(args))
    except RunInterrupted as stop:
        print(f"grlsnam: interrupted at {stop.timesteps} env-steps (checkpointed in {stop.out}); "
              f"continue with: {resume_command(invocation(args))}", file=sys.stderr)
        return 130
    print(json.dumps(summary, indent=1))
    print(f"wrote {Path(out) / 'best.zip'} (use: grlsnam navigate --method {args.algo}-{args.control} "
          f"--rl-checkpoint {Path(out) / 'best.zip'} ...)")
    return 0


def cmd_sweep_rl(args) -> int:
    from training.rl.sweep import SweepInterrupted, sweep
    from training.rl.train_rl import default_config, load_config

    _check_number("--workers", args.workers, 1, 1024, integer=True)
    if args.timesteps is not None:
        _check_number("--timesteps", args.timesteps, 1, 10**9, integer=True)
    for s in args.seeds:
        _check_number("--seeds", s, 0, 2**31 - 1, integer=True)
    from .distributed import check_backend

    check_backend(args.backend, args.address)
    # each algorithm with its own default config unless one is given
    configs = {a: load_config(args.config or default_config(a)) for a in args.algos}
    try:
        rows = sweep(args.algos, args.controls, args.seeds, configs, args.out, backend=args.backend,
                     workers=args.workers, address=args.address, timesteps=args.timesteps)
    except SweepInterrupted as stop:   # every run resumes from its checkpoint: the same command continues
        saved = ("the running ones were stopped at their last periodic checkpoint" if args.backend == "ray" else
                 "the running ones saved a checkpoint")
        print(f"grlsnam: interrupted: {stop.finished} of {stop.total} runs ended, {saved}; continue with: "
              f"{invocation(args)}", file=sys.stderr)
        return 130
    print(f"wrote {Path(args.out) / 'sweep.md'} ({len(rows)} runs)")
    return 0


def cmd_eval(args) -> int:
    from eval.evaluate import main_eval

    return main_eval(args)


def cmd_bench_eval(args) -> int:
    from eval import bench_eval

    from .distributed import check_backend

    check_backend(args.backend)
    check_output_file("--out", args.out)
    bench_eval.run(args.scenes, args.out, backends=("pool", "ray") if args.backend == "ray" else ("pool",))
    return 0


def _add_scene_args(p):
    from .world.generators import GENERATORS

    p.add_argument("--scene", help="scene JSON")
    p.add_argument("--generator", choices=list(GENERATORS), help="scene generator (with --seed)")
    p.add_argument("--seed", dest="seed_scene", type=int, help="generator seed (with --generator)")
    p.add_argument("--dungeon", help="dungeon map PNG")
    p.add_argument("--resolution", type=float, help="m/px of the --dungeon map, in [0.005, 1] (default: 0.05)")


def cmd_bench_env(args) -> int:
    from eval import bench_env

    for n in args.envs:
        _check_number("--envs", n, 1, 1024, integer=True)
    _check_number("--steps", args.steps, 1, 10**6, integer=True)
    _check_number("--repeats", args.repeats, 1, 100, integer=True)
    check_output_file("--out", args.out)
    bench_env.run(args.controls, args.envs, args.steps, args.repeats, args.out)
    print(f"wrote {args.out}")
    return 0


def cmd_gradcheck(args) -> int:
    from .physics import gradcheck

    results = gradcheck.run_all()
    if args.json:
        print(json.dumps([r.as_dict() for r in results], indent=1))
    else:
        print(gradcheck.format_table(results))
    return 0 if all(r.passed for r in results) else 1


def cmd_bench_kernels(args) -> int:
    from eval import bench_kernels

    if any(b < 1 for b in args.batches):
        raise GrlsnamInputError("--batches", args.batches, "batch sizes must be >= 1")
    _check_number("--repeats", args.repeats, 1, 1000, integer=True)
    check_output_file("--out", args.out)
    print(bench_kernels.format_rows([]))
    bench_kernels.run(args.batches, args.out, args.repeats)
    print(f"wrote {args.out}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    from .baselines.registry import METHODS
    from .world.generators import GENERATORS

    ap = argparse.ArgumentParser(
        prog="grlsnam", description="GRL-SNAM on NVIDIA Warp",
        epilog="Bad input: a one-line error naming the field and value, exit code 2, nothing written (a mistyped "
               "option also prints the usage). Docs: README.md and docs/.")
    sub = ap.add_subparsers(dest="command", required=True)

    p = sub.add_parser("demo", help="physics demo: a ring squeezes through a gap narrower than its rest diameter")
    p.add_argument("--out", default="results/demo", help="output folder (default: %(default)s)")
    p.add_argument("--steps", type=int, default=900, help="integration steps of tau = 0.03 s (default: %(default)s)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=cmd_demo)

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

    p = sub.add_parser("navigate", help="run the GRL-SNAM navigator (Algorithm 3) on one scene")
    _add_device(p)
    _add_scene_args(p)
    p.add_argument("--out", required=True, help="output folder: episode.json, rollout.png, trace.png")
    p.add_argument("--method", default="grlsnam",
                   choices=list(METHODS),
                   help="navigator or baseline (default: %(default)s)")
    p.add_argument("--meta-policy",
                   help="grlsnam only: 'constant' (E.2, the default), 'learned' (the shipped checkpoint) or a "
                        "checkpoint file")
    p.add_argument("--episode-seed", dest="seed", type=int, default=0, help="seed of the sensing noise")
    p.add_argument("--rl-checkpoint", help="a deep-RL method's policy zip (default: the shipped grlsnam/checkpoints/rl/METHOD.zip)")
    p.add_argument("--t-max", type=int, default=None,
                   help="episode length limit in steps of tau = 0.03 s (default: the navigator allows max(2000, 3 x straight distance / (v_min tau)) steps)")
    p.add_argument("--animate", action="store_true", help="also write rollout.gif")
    p.add_argument("--no-adapt", action="store_true", help="grlsnam ablation: online adaptation off")
    p.add_argument("--no-port", action="store_true", help="grlsnam ablation: port correction off")
    p.add_argument("--rigid", action="store_true", help="grlsnam ablation: rigid ring (no deformation)")
    p.add_argument("--fixed-sensor", action="store_true", help="grlsnam ablation: sensor adaptation off")
    p.add_argument("--no-waypoints", action="store_true", help="grlsnam ablation: the stage exit itself is the goal (no waypoints)")
    p.add_argument("--goal-per-sample", action="store_true",
                   help="grlsnam: the goal force on every ring sample (Algorithm 1 line 9) instead of on the centre")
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

    p = sub.add_parser("field", help="Fig. 4: goal, barrier and composed force fields")
    _add_scene_args(p)
    p.add_argument("--out", required=True, help="image file (.png, .jpg, .pdf, .svg)")
    p.add_argument("--at", nargs=2, metavar=("X", "Y"), help="grid centre in m (default: the start)")
    p.add_argument("--half", type=float, default=1.5, help="half width of the grid in m, in [0.05, 50] (default: %(default)s)")
    p.add_argument("--n", type=int, default=21, help="grid points per side, in [2, 400] (default: %(default)s)")
    p.set_defaults(func=cmd_field)

    p = sub.add_parser("eval", help="evaluate methods on a suite; writes report.md, summary.csv and figures")
    _add_device(p)
    from eval.suite import SUITE_DIR

    suites = sorted(q.stem for q in SUITE_DIR.glob("*.json"))
    p.add_argument("--suite", default=None, help=f"built-in suite name ({', '.join(suites)}) or a suite JSON file "
                   "(default: default)")
    p.add_argument("--scenes", nargs="+", help="scene JSON files instead of a suite")
    p.add_argument("--methods", help="comma-separated method names")
    p.add_argument("--trials", type=int, help="trials per scene (trial 0 keeps the start; later ones jitter it)")
    p.add_argument("--out", help="output folder (default results/<suite name>)")
    p.add_argument("--workers", type=int, default=2,
                   help="worker processes (with --backend ray: the local Ray instance's CPUs), >= 1 (default: %(default)s)")
    p.add_argument("--backend", choices=["pool", "ray"], default="pool",
                   help="pool: a process pool on this machine (default); ray: Ray tasks (pip install 'grlsnam[distributed]')")
    p.add_argument("--address", help="with --backend ray: the Ray cluster to join: HOST:6379 (its head), auto, or "
                                     "ray://HOST:10001 (needs ray[client]); default: start a local instance")
    p.add_argument("--resume", action="store_true",
                   help="reuse the episodes in episodes.jsonl of this very work (same scene, method config and seed: "
                        "the key's digest); run the rest, and errors, again")
    p.add_argument("--json", action="store_true", help="print the summary rows as JSON")
    p.set_defaults(func=cmd_eval)

    p = sub.add_parser("train", help="train the meta-policy g_xi (Algorithm 2) with gradients from Warp rollouts")
    _add_device(p)
    from training.configs import DEFAULT_CONFIG

    p.add_argument("--config", default=str(DEFAULT_CONFIG),
                   help="training config JSON (default: the shipped training/configs/default.json)")
    p.add_argument("--out", help="output folder (default results/train)")
    p.add_argument("--resume", action="store_true", help="continue from DIR/checkpoint.pt")
    p.add_argument("--quiet", action="store_true", help="no progress bars")
    p.set_defaults(func=cmd_train)

    p = sub.add_parser("train-rl", help="train a deep-RL baseline (PPO, SAC, TRPO) on StageNav, train scenes only")
    from .baselines.deep_rl import ALGOS, CONTROLS

    p.add_argument("--algo", required=True, choices=list(ALGOS), help="algorithm (SB3 PPO/SAC, sb3-contrib TRPO)")
    p.add_argument("--control", required=True, choices=list(CONTROLS),
                   help="kin: velocity of a rigid disc; dyn: force on a damped point mass; coeff: the Hamiltonian's "
                        "coefficients for the Warp ring physics")
    p.add_argument("--config", help="RL config JSON (default: training/configs/rl/ALGO.json)")
    p.add_argument("--timesteps", type=int, help="env-steps (decisions) to train, overriding the config's total_timesteps")
    p.add_argument("--out", help="output folder (default results/rl/ALGO-CONTROL)")
    p.add_argument("--resume", action="store_true", help="continue from OUT/checkpoint.zip and OUT/state.json")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=cmd_train_rl)

    p = sub.add_parser("sweep-rl", help="algorithm x control x seed deep-RL training runs, in a process pool or on Ray")
    p.add_argument("--algos", nargs="+", default=list(ALGOS), choices=list(ALGOS), help="algorithms (default: all)")
    p.add_argument("--controls", nargs="+", default=list(CONTROLS), choices=list(CONTROLS), help="controls (default: all)")
    p.add_argument("--seeds", type=int, nargs="+", default=[0], help="training seeds (default: %(default)s)")
    p.add_argument("--config", help="one RL config for every algorithm (default: training/configs/rl/ALGO.json each)")
    p.add_argument("--timesteps", type=int, help="env-steps per run, overriding the configs' total_timesteps")
    p.add_argument("--out", required=True, help="output folder: one subfolder per run, sweep.json, sweep.md")
    p.add_argument("--backend", choices=["pool", "ray"], default="pool", help="pool (default) or ray")
    p.add_argument("--address", help="with --backend ray: the Ray cluster to join: HOST:6379 (its head), auto, or "
                                     "ray://HOST:10001 (needs ray[client]); default: start a local instance")
    p.add_argument("--workers", type=int, default=2, help="runs side by side (local Ray: its CPUs), >= 1 (default: %(default)s)")
    p.set_defaults(func=cmd_sweep_rl)

    p = sub.add_parser("gradcheck", help="tape gradients against finite differences (float64)")
    p.add_argument("--json", action="store_true", help="print the rows as JSON instead of a table")
    p.set_defaults(func=cmd_gradcheck)

    bench = sub.add_parser("bench", help="benchmarks")
    bsub = bench.add_subparsers(dest="bench_command", required=True)
    p = bsub.add_parser("kernels", help="Warp vs torch: one step and a 6-step forward+backward")
    _add_device(p)
    p.add_argument("--batches", type=int, nargs="+", default=[1, 16, 64, 256, 1024],
                   help="batch sizes (robots per launch), each >= 1 (default: %(default)s)")
    p.add_argument("--repeats", type=int, default=7, help="timed repeats per case, in [1, 1000]; the best (the least noisy on a shared machine) counts (default: %(default)s)")
    p.add_argument("--out", default="results/bench/kernels.json", help="JSON file to write (default: %(default)s)")
    p.set_defaults(func=cmd_bench_kernels)
    p = bsub.add_parser("navigator", help="navigator env-steps per second and where the time goes")
    _add_device(p)
    p.add_argument("--batches", type=int, nargs="+", default=[1, 16, 128],
                   help="scenes run side by side, each >= 1 (default: %(default)s)")
    p.add_argument("--steps", type=int, default=300, help="navigator steps per run, >= 1 (default: %(default)s)")
    p.add_argument("--repeats", type=int, default=3,
                   help="runs per batch size, taking turns; the best counts (default: %(default)s)")
    p.add_argument("--out", default="results/bench/navigator.json", help="JSON file to write (default: %(default)s)")
    p.add_argument("--frame-rollout", action="store_true",
                   help="also run the frame policy's logging-only rollout (the navigator before it became optional)")
    p.set_defaults(func=cmd_bench_navigator)
    p = bsub.add_parser("env", help="StageNav env-steps per second: the batched VecEnv against SB3's Dummy/SubprocVecEnv")
    _add_device(p)
    p.add_argument("--controls", nargs="+", default=["kin", "coeff"], choices=list(CONTROLS),
                   help="action parameterisations to time (default: %(default)s)")
    p.add_argument("--envs", type=int, nargs="+", default=[1, 8, 32],
                   help="environments stepped together, each in [1, 1024] (default: %(default)s)")
    p.add_argument("--steps", type=int, default=200, help="decisions per run, >= 1 (default: %(default)s)")
    p.add_argument("--repeats", type=int, default=2, help="runs per case, taking turns; the best counts (default: %(default)s)")
    p.add_argument("--out", default="results/bench/env.json", help="JSON file to write (default: %(default)s)")
    p.set_defaults(func=cmd_bench_env)
    p = bsub.add_parser("eval", help="evaluation episodes per minute per method, one and two workers")
    _add_device(p)
    p.add_argument("--scenes", type=int, default=4,
                   help="scenes per method, an equal share from each split of the default suite (test-id, "
                        "test-ood): a multiple of 2 (default: %(default)s)")
    p.add_argument("--backend", choices=["pool", "ray"], default="pool",
                   help="ray: also time the same jobs as Ray tasks on a local instance, beside the pool")
    p.add_argument("--out", default="results/bench/eval.json", help="JSON file to write (default: %(default)s)")
    p.set_defaults(func=cmd_bench_eval)
    return ap


def _add_device(p):
    p.add_argument("--device", default=None,
                   help="Warp device for the physics: cpu (default), cuda or cuda:N (grlsnam.device)")


def main(argv=None) -> int:
    ap = build_parser()
    args = ap.parse_args(argv)
    args.argv = list(sys.argv[1:] if argv is None else argv)   # the command line, for records and continue lines
    if getattr(args, "steps", 1) is not None and getattr(args, "steps", 1) < 1:
        print(f"grlsnam: error: --steps: must be >= 1 (got {args.steps})", file=sys.stderr)
        return 2
    try:
        if hasattr(args, "device"):  # every command with --device: the flag, else $GRLSNAM_DEVICE, else the CPU
            from .device import select
            select(args.device)
        return int(args.func(args) or 0)
    except GrlsnamInputError as exc:
        print(f"grlsnam: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("grlsnam: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
