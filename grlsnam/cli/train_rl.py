"""``grlsnam train-rl``: one deep-RL baseline trained on StageNav, train scenes only (training.rl.train_rl)."""

from __future__ import annotations

import json
import sys
from pathlib import Path

from ..invocation import invocation, resume_command
from .common import check_number


def cmd_train_rl(args) -> int:
    from training.rl.train_rl import RunInterrupted, default_config, load_config, train_rl

    cfg = load_config(args.config or default_config(args.algo))
    if args.timesteps is not None:
        check_number("--timesteps", args.timesteps, 1, 10**9, integer=True)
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


def add_parser(sub):
    p = sub.add_parser("train-rl", help="train a deep-RL baseline (PPO, SAC, TRPO) on StageNav, train scenes only")
    from ..baselines.deep_rl import ALGOS, CONTROLS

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
