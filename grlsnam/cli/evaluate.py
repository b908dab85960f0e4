"""``grlsnam eval``: methods on a suite, the report, the summary table and the figures (eval.evaluate)."""

from __future__ import annotations

from .common import add_device



def cmd_eval(args) -> int:
    from eval.evaluate import main_eval

    return main_eval(args)


def add_parser(sub):
    p = sub.add_parser("eval", help="evaluate methods on a suite; writes report.md, summary.csv and figures")
    add_device(p)
    from eval.suite import SUITE_DIR

    suites = sorted(q.stem for q in SUITE_DIR.glob("*.json"))
    p.add_argument("--suite", default=None, help=f"built-in suite name ({', '.join(suites)}) or a suite JSON file "
                   "(default: default)")
    p.add_argument("--scenes", nargs="+", help="scene JSON files instead of a suite")
    p.add_argument("--methods", help="comma-separated method names")
    p.add_argument("--meta-policy", help="with --scenes or --methods: the meta-policy of every method that takes one "
                                         "(grlsnam): 'constant' (E.2, the default), 'learned' (the shipped checkpoint), "
                                         "'best-constant' (the shipped context-free reference) or a checkpoint file")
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
