"""Issue 27's navigation claim, paired: a learned meta-policy against the best constant and E.2.

    python -m eval.studies.learning_claims results/learned-large [--method grlsnam-learned]
        [--against grlsnam-best-constant --against grlsnam] [--perturbation NAME] [--json OUT]

On the episodes of one suite run (``episodes.jsonl``), for each split and for all splits together,
the method against each reference on the same (split, scene, trial, perturbation): SPL over *every*
episode (a failure counts 0, and so does an episode that ended in an error) as the mean paired difference with its 95 % bootstrap interval and a two-sided
Wilcoxon signed-rank p, the successes of each with the exact sign test on the episodes only one
solved, and the collisions of each. "Strictly better in SPL" is claimed only where the mean
difference is positive and p < 0.05.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np
from scipy.stats import binomtest, wilcoxon

from grlsnam import jsonio
from grlsnam.errors import GrlsnamInputError

from ..intervals import bootstrap_mean
from ..report import ALPHA, MIN_PAIRS, episodes_by_pair
from ..runner import read_done


def _solved(r: dict) -> bool:
    return r.get("error") is None and bool(r.get("success"))


def _spl_all(r: dict) -> float:
    return float(r["spl"]) if _solved(r) and r.get("spl") is not None else 0.0


def _collision(r: dict) -> bool:
    return r.get("termination") == "collision"


def compare(records: list[dict], method: str, reference: str, split: str | None, perturbation=None) -> dict:
    pairs = [v for v in episodes_by_pair(records, split, perturbation, errors=True).values()
             if method in v and reference in v]
    d = np.array([_spl_all(v[method]) - _spl_all(v[reference]) for v in pairs])
    only_m = sum(_solved(v[method]) and not _solved(v[reference]) for v in pairs)
    only_r = sum(_solved(v[reference]) and not _solved(v[method]) for v in pairs)
    p = float(wilcoxon(d).pvalue) if np.count_nonzero(d) >= MIN_PAIRS else (1.0 if len(d) and not d.any() else None)
    lo_hi = bootstrap_mean(list(d))
    mean = float(d.mean()) if len(d) else None
    return {"pairs": len(pairs),
            "spl_all": {"method": round(float(np.mean([_spl_all(v[method]) for v in pairs])), 4) if pairs else None,
                        "reference": round(float(np.mean([_spl_all(v[reference]) for v in pairs])), 4) if pairs else None,
                        "mean_difference": None if mean is None else round(mean, 4),
                        "difference_95ci": None if lo_hi is None else [round(x, 4) for x in lo_hi],
                        "wilcoxon_p": p, "method_better": int((d > 0).sum()), "reference_better": int((d < 0).sum()),
                        "strictly_better": bool(mean is not None and mean > 0 and p is not None and p < ALPHA)},
            "success": {"method": sum(_solved(v[method]) for v in pairs),
                        "reference": sum(_solved(v[reference]) for v in pairs),
                        "only_method": only_m, "only_reference": only_r,
                        "sign_p": float(binomtest(only_m, only_m + only_r).pvalue) if only_m + only_r else 1.0},
            "collisions": {"method": sum(_collision(v[method]) for v in pairs),
                           "reference": sum(_collision(v[reference]) for v in pairs)}}


def claims(folder: Path, method: str, references: list[str], perturbation=None) -> dict:
    path = Path(folder) / "episodes.jsonl"
    if not path.exists():
        raise GrlsnamInputError("folder", str(folder), "has no episodes.jsonl: run grlsnam eval first")
    records = list(read_done(path).values())
    names = {r["method"] for r in records}
    for m in (method, *references):
        if m not in names:
            raise GrlsnamInputError("--method" if m == method else "--against", m, f"not in this run's methods {sorted(names)}")
    splits = sorted({r["split"] for r in records})
    return {ref: {s or "all": compare(records, method, ref, s, perturbation) for s in [*splits, None]}
            for ref in references}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m eval.studies.learning_claims", description=__doc__.split("\n\n")[0])
    ap.add_argument("folder", help="a suite's output folder, e.g. results/learned-large")
    ap.add_argument("--method", default="grlsnam-learned")
    ap.add_argument("--against", action="append", help="a reference method (repeatable; default: "
                                                        "grlsnam-best-constant and grlsnam)")
    ap.add_argument("--perturbation", help="only this perturbation's episodes")
    ap.add_argument("--json", help="also write the result here")
    a = ap.parse_args(argv)
    try:
        out = claims(Path(a.folder), a.method, a.against or ["grlsnam-best-constant", "grlsnam"], a.perturbation)
    except GrlsnamInputError as exc:
        print(f"python -m eval.studies.learning_claims: error: {exc}", file=sys.stderr)
        return 2
    print(json.dumps(out, indent=1))
    if a.json:
        jsonio.write(a.json, out, indent=1)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
