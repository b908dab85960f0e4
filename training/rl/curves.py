"""The held-back success curves of deep-RL training runs in one figure, from their records
(``best.json`` of a run, or the shipped ``grlsnam/checkpoints/rl/*.json``); by default the shipped
records, drawn into the docs' figure.

    python -m training.rl.curves [--records F.json ...] [--out docs/img/rl_learning_curves.png]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from grlsnam import jsonio
from grlsnam.baselines.deep_rl import ALGOS, CHECKPOINT_DIR, CONTROLS
from grlsnam.errors import GrlsnamInputError, check_output_file, is_number


def plot(records: list[dict], out: Path) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(CONTROLS), figsize=(4.2 * len(CONTROLS), 3.3), dpi=110, sharey=True)
    for ax, control in zip(axes, CONTROLS):
        for rec in records:
            if rec.get("control") != control or not rec.get("curve"):
                continue
            x = [r["timesteps"] for r in rec["curve"]]
            ax.plot(x, [r["success_rate"] for r in rec["curve"]], "o-", ms=3, label=rec.get("algo", "?").upper())
        ax.set_title(f"control: {control}")
        ax.set_xlabel("env-steps (decisions)")
        ax.set_ylim(-0.03, 1.03)
        ax.grid(alpha=0.3)
        ax.ticklabel_format(axis="x", style="sci", scilimits=(3, 3))
        ax.legend(loc="best", fontsize=8)
    axes[0].set_ylabel("success, held-back train scenes")
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out)
    plt.close(fig)
    return out


def check_record(rec, path) -> dict:
    """A deep-RL run record: its algorithm, control and a curve of (timesteps, success_rate) points."""
    ok = (isinstance(rec, dict) and rec.get("algo") in ALGOS and rec.get("control") in CONTROLS
          and isinstance(rec.get("curve"), list) and rec["curve"]
          and all(isinstance(r, dict) and is_number(r.get("timesteps")) and is_number(r.get("success_rate"))
                  for r in rec["curve"]))
    if not ok:
        raise GrlsnamInputError("--records", str(path), "is not a deep-RL run record (algo, control and a curve of "
                                                       "timesteps and success_rate)")
    return rec


def main(argv=None) -> int:
    from grlsnam.invocation import doc_summary
    ap = argparse.ArgumentParser(description=doc_summary(__doc__))
    ap.add_argument("--records", nargs="+", help="run records (default: the shipped policies' records)")
    ap.add_argument("--out", default="docs/img/rl_learning_curves.png", help="image file (default: %(default)s)")
    a = ap.parse_args(argv)
    paths = a.records or [CHECKPOINT_DIR / f"{al}-{c}.json" for al in ALGOS for c in CONTROLS]
    try:
        recs = [check_record(jsonio.read(p, "--records"), p) for p in paths]
        check_output_file("--out", a.out)
    except GrlsnamInputError as exc:
        print(f"training.rl.curves: error: {exc}", file=sys.stderr)
        return 2
    print(f"wrote {plot(recs, Path(a.out))}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
