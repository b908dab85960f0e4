"""``grlsnam train``: the meta-policy g_xi trained by Algorithm 2 (training.train)."""

from __future__ import annotations

import json
import sys
from pathlib import Path

from ..errors import check_output_folder
from ..invocation import invocation, resume_command
from .common import add_device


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


def add_parser(sub):
    p = sub.add_parser("train", help="train the meta-policy g_xi (Algorithm 2) with gradients from Warp rollouts")
    add_device(p)
    from training.configs import DEFAULT_CONFIG

    p.add_argument("--config", default=str(DEFAULT_CONFIG),
                   help="training config JSON (default: the shipped training/configs/default.json)")
    p.add_argument("--out", help="output folder (default results/train)")
    p.add_argument("--resume", action="store_true", help="continue from DIR/checkpoint.pt")
    p.add_argument("--quiet", action="store_true", help="no progress bars")
    p.set_defaults(func=cmd_train)
