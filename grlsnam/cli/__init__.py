"""The ``grlsnam`` command line: one module per command (each an ``add_parser(sub)`` that sets its
``func``), assembled here in the order ``grlsnam --help`` lists them.

    grlsnam demo [--out results/demo]                     physics demo (ring through a narrow gap)
    grlsnam scene show FILE --out F.png [--path]          draw a scene (JSON or dungeon PNG)
    grlsnam scene generate --generator NAME --seed N --out F.json [--family F]
    grlsnam scene dungeon MAP.png --out F.json [--resolution 0.05]
    grlsnam navigate (--scene F.json | --generator NAME --seed N | --dungeon F.png) --out DIR [--method NAME]
    grlsnam field (--scene F.json | --generator NAME --seed N | --dungeon F.png) --out F.png
    grlsnam show RESULTS --scene S --method M [--trial T] [--out F.gif|F.png] [--speed X]   one episode of an evaluation
    grlsnam eval [--suite default|FILE] [--scenes A.json ...] [--methods a,b] [--trials N] [--out DIR] [--resume] [--json]
    grlsnam train --config training/configs/default.json [--out DIR] [--resume]
    grlsnam gradcheck [--json] [--dtype float32|float64|both] [--steps N]   tape gradients vs finite differences
    grlsnam bench kernels [--batches ...] [--out F.json]  Warp vs torch kernel timings
    grlsnam bench navigator [--batches 1 16 128]          navigator env-steps per second
    grlsnam bench eval                                    evaluation episodes per minute, 1 and 2 workers

Bad input: one line on stderr and exit code 2, nothing written (a mistyped option also prints the
usage, as argparse does).
"""

from __future__ import annotations

import argparse
import sys

from ..errors import GrlsnamInputError
from . import bench, demo, evaluate, field, gradcheck, navigate, scene, show, sweep_rl, train, train_rl

COMMANDS = (demo, scene, navigate, show, field, evaluate, train, train_rl, sweep_rl, gradcheck, bench)


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(
        prog="grlsnam", description="GRL-SNAM on NVIDIA Warp",
        epilog="Bad input: a one-line error naming the field and value, exit code 2, nothing written (a mistyped "
               "option also prints the usage). Docs: README.md and docs/.")
    sub = ap.add_subparsers(dest="command", required=True)
    for command in COMMANDS:
        command.add_parser(sub)
    return ap


def main(argv=None) -> int:
    try:
        ap = build_parser()   # asks the method registry (a plugin module named in $GRLSNAM_METHODS may be bad)
    except GrlsnamInputError as exc:
        print(f"grlsnam: error: {exc}", file=sys.stderr)
        return 2
    args = ap.parse_args(argv)
    args.argv = list(sys.argv[1:] if argv is None else argv)   # the command line, for records and continue lines
    if getattr(args, "steps", 1) is not None and getattr(args, "steps", 1) < 1:
        print(f"grlsnam: error: --steps: must be >= 1 (got {args.steps})", file=sys.stderr)
        return 2
    try:
        if hasattr(args, "device"):  # every command with --device: the flag, else $GRLSNAM_DEVICE, else the CPU
            from ..device import select
            select(args.device)
        return int(args.func(args) or 0)
    except GrlsnamInputError as exc:
        print(f"grlsnam: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("grlsnam: interrupted", file=sys.stderr)
        return 130

