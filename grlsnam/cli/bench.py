"""``grlsnam bench kernels | navigator | env | eval``: the benchmarks (eval.bench)."""

from __future__ import annotations

from ..errors import GrlsnamInputError, check_output_file
from .common import add_device, check_number


def cmd_bench_kernels(args) -> int:
    from eval.bench import kernels as bench_kernels

    if any(b < 1 for b in args.batches):
        raise GrlsnamInputError("--batches", args.batches, "batch sizes must be >= 1")
    check_number("--repeats", args.repeats, 1, 1000, integer=True)
    check_output_file("--out", args.out)
    print(bench_kernels.format_rows([]))
    bench_kernels.run(args.batches, args.out, args.repeats)
    print(f"wrote {args.out}")
    return 0


def cmd_bench_navigator(args) -> int:
    from eval.bench import navigator as bench_navigator

    if any(b < 1 for b in args.batches):
        raise GrlsnamInputError("--batches", args.batches, "batch sizes must be >= 1")
    if args.repeats < 1 or args.steps < 1:
        raise GrlsnamInputError("--repeats" if args.repeats < 1 else "--steps", min(args.repeats, args.steps), "must be >= 1")
    check_output_file("--out", args.out)
    bench_navigator.run(args.batches, args.steps, args.out, args.repeats, args.frame_rollout)
    print(f"wrote {args.out}")
    return 0


def cmd_bench_env(args) -> int:
    from eval.bench import env as bench_env

    for n in args.envs:
        check_number("--envs", n, 1, 1024, integer=True)
    check_number("--steps", args.steps, 1, 10**6, integer=True)
    check_number("--repeats", args.repeats, 1, 100, integer=True)
    check_output_file("--out", args.out)
    bench_env.run(args.controls, args.envs, args.steps, args.repeats, args.out)
    print(f"wrote {args.out}")
    return 0


def cmd_bench_eval(args) -> int:
    from eval.bench import evaluation as bench_eval

    from ..distributed import check_backend

    check_backend(args.backend)
    check_output_file("--out", args.out)
    bench_eval.run(args.scenes, args.out, backends=("pool", "ray") if args.backend == "ray" else ("pool",))
    return 0


def add_parser(sub):
    from ..baselines.deep_rl import CONTROLS

    bench = sub.add_parser("bench", help="benchmarks")
    bsub = bench.add_subparsers(dest="bench_command", required=True)
    p = bsub.add_parser("kernels", help="Warp vs torch: one step and a 6-step forward+backward")
    add_device(p)
    p.add_argument("--batches", type=int, nargs="+", default=[1, 16, 64, 256, 1024],
                   help="batch sizes (robots per launch), each >= 1 (default: %(default)s)")
    p.add_argument("--repeats", type=int, default=7, help="timed repeats per case, in [1, 1000]; the best (the least noisy on a shared machine) counts (default: %(default)s)")
    p.add_argument("--out", default="results/bench/kernels.json", help="JSON file to write (default: %(default)s)")
    p.set_defaults(func=cmd_bench_kernels)
    p = bsub.add_parser("navigator", help="navigator env-steps per second and where the time goes")
    add_device(p)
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
    add_device(p)
    p.add_argument("--controls", nargs="+", default=["kin", "coeff"], choices=list(CONTROLS),
                   help="action parameterisations to time (default: %(default)s)")
    p.add_argument("--envs", type=int, nargs="+", default=[1, 8, 32],
                   help="environments stepped together, each in [1, 1024] (default: %(default)s)")
    p.add_argument("--steps", type=int, default=200, help="decisions per run, >= 1 (default: %(default)s)")
    p.add_argument("--repeats", type=int, default=2, help="runs per case, taking turns; the best counts (default: %(default)s)")
    p.add_argument("--out", default="results/bench/env.json", help="JSON file to write (default: %(default)s)")
    p.set_defaults(func=cmd_bench_env)
    p = bsub.add_parser("eval", help="evaluation episodes per minute per method, one and two workers")
    add_device(p)
    p.add_argument("--scenes", type=int, default=4,
                   help="scenes per method, an equal share from each split of the default suite (test-id, "
                        "test-ood): a multiple of 2 (default: %(default)s)")
    p.add_argument("--backend", choices=["pool", "ray"], default="pool",
                   help="ray: also time the same jobs as Ray tasks on a local instance, beside the pool")
    p.add_argument("--out", default="results/bench/eval.json", help="JSON file to write (default: %(default)s)")
    p.set_defaults(func=cmd_bench_eval)
