"""``grlsnam sweep-rl``: algorithm x control x seed deep-RL training runs, in a process pool or on Ray."""

from __future__ import annotations

import sys
from pathlib import Path

from ..invocation import invocation
from .common import check_number


def cmd_sweep_rl(args) -> int:
    from training.rl.sweep import SweepInterrupted, sweep
    from training.rl.train_rl import default_config, load_config

    check_number("--workers", args.workers, 1, 1024, integer=True)
    if args.timesteps is not None:
        check_number("--timesteps", args.timesteps, 1, 10**9, integer=True)
    for s in args.seeds:
        check_number("--seeds", s, 0, 2**31 - 1, integer=True)
    from ..distributed import check_backend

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


def add_parser(sub):
    from ..baselines.deep_rl import ALGOS, CONTROLS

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
