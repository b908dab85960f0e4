"""Tables of an evaluation run: ``summary.csv`` and ``report.md`` (with the paper's numbers beside
ours, clearly labelled), from ``episodes.jsonl``."""

from __future__ import annotations

import csv
import datetime
import os
import platform
from pathlib import Path

import numpy as np

from grlsnam.navigation import metrics as registry
from grlsnam.navigation.metrics import summarize_group, table_metrics

from .intervals import bootstrap_mean, fmt_interval, mean_cell, measure, rate_cell

# Paper Table 1 / Table 4 (success-only runs) and Table 6, as printed; for comparison only.
PAPER_TABLE1 = {
    "potential-field": {"spl": 0.77, "detour": 1.42, "min_clearance": 0.18, "mapping_pct": 10.3},
    "cbf": {"spl": 0.96, "detour": 1.04, "min_clearance": 0.32, "mapping_pct": 11.2},
    "grlsnam": {"spl": 0.95, "detour": 1.09, "min_clearance": 0.26, "mapping_pct": 10.7},
    "PPO": {"spl": 0.07, "detour": 1.65, "min_clearance": -0.09, "mapping_pct": 14.7},
    "TRPO": {"spl": 0.57, "detour": 1.44, "min_clearance": 0.004, "mapping_pct": 14.3},
    "SAC": {"spl": 0.57, "detour": 1.53, "min_clearance": 0.004, "mapping_pct": 14.6},
}
PAPER_TABLE6 = [("Nominal (0.0, 1.0)", 98.7, 0.82, 0.36, 0.3), ("Mild Noise (0.05, 0.9)", 91.3, 0.79, 0.33, 0.7),
                ("Severe Noise (0.10, 0.7)", 87.1, 0.72, 0.29, 1.1)]

GROUP_COLUMNS = ("split", "method", "perturbation", "episodes", "successes", "errors")


def columns() -> tuple:
    """summary.csv's columns: the group's, then the metric registry's (grlsnam.navigation.metrics)
    in its order, read when a report is written."""
    return GROUP_COLUMNS + tuple(m.column for m in registry.SUMMARY_METRICS)


def aggregate(records: list[dict], split: str | None, method: str, perturbation: str | None = None) -> dict:
    """One summary row: the group's counts and every registered metric over its population."""
    rs = [r for r in records if r["method"] == method and (split is None or r["split"] == split)
          and (perturbation is None or r.get("perturbation") == perturbation)]
    ok = [r for r in rs if r.get("error") is None]
    row = {"split": split or "all", "method": method, "perturbation": perturbation or "all", "episodes": len(rs),
           "successes": sum(1 for r in ok if r["success"]), "errors": len(rs) - len(ok)}
    row.update(summarize_group(rs))
    return row


def episodes_by_pair(records: list[dict], split: str | None, perturbation, errors: bool = False) -> dict:
    """The records of one split (all splits with None; and perturbation, unless None) by (split,
    scene, trial, perturbation), then by method: the pairing of the paired tables. An episode that
    ended in an error is left out unless ``errors`` (then its caller counts it as a failure)."""
    by = {}
    for r in records:
        if (split is None or r["split"] == split) and (errors or r.get("error") is None) and \
                (perturbation is None or r.get("perturbation") == perturbation):
            by.setdefault((r["split"], r["scene_index"], r["trial"], r.get("perturbation")), {})[r["method"]] = r
    return by


MIN_PAIRS = 6     # fewer paired episodes cannot reach p < 0.05 in a two-sided signed-rank or sign test
ALPHA = 0.05


def quality_metrics() -> list:
    """The registry's quality columns with a better direction, over successful runs."""
    return [m for m in registry.SUMMARY_METRICS if m.better and m.population == "success"]


def paired_difference(records: list[dict], method: str, reference: str, metric, perturbation) -> dict:
    """``metric`` of ``method`` minus the reference's on the episodes (split, scene, trial) both
    solved: n, the mean and median difference, the mean's 95 % bootstrap interval and the two-sided
    Wilcoxon signed-rank p (1 where every difference is 0; None below MIN_PAIRS non-zero
    differences: the signed-rank test drops the zeros)."""
    from scipy.stats import wilcoxon

    d = []
    for v in episodes_by_pair(records, None, perturbation).values():
        if method in v and reference in v and v[method]["success"] and v[reference]["success"]:
            a, b = v[method].get(metric.field), v[reference].get(metric.field)
            if a is not None and b is not None and np.isfinite(a) and np.isfinite(b):
                d.append((a - b) * metric.scale)
    out = {"n": len(d), "mean": float(np.mean(d)) if d else None, "median": float(np.median(d)) if d else None,
           "interval": bootstrap_mean(d), "p": None}
    if np.count_nonzero(d) >= MIN_PAIRS:
        out["p"] = float(wilcoxon(d).pvalue)
    elif len(d) >= MIN_PAIRS and not np.any(d):
        out["p"] = 1.0
    return out


def paired_differences(records: list[dict], methods: list, reference: str, perturbation) -> dict:
    """{(method, column): :func:`paired_difference`} for every other method and quality metric: the
    paired tests a report's quality table and "who wins" both read (computed once)."""
    return {(o, m.column): paired_difference(records, o, reference, m, perturbation)
            for o in methods if o != reference for m in quality_metrics()}


def paired_success(records: list[dict], method: str, reference: str, perturbation, split: str | None = None) -> dict:
    """Success of ``method`` against the reference on the same episodes (of one split, or all): the
    pairs, those only one of the two solved, the exact two-sided sign test on those (McNemar's exact
    test) as ``sign_p``, and ``p`` the same where there are MIN_PAIRS pairs (else None)."""
    from scipy.stats import binomtest

    pairs = [v for v in episodes_by_pair(records, split, perturbation).values() if method in v and reference in v]
    only_m = sum(v[method]["success"] and not v[reference]["success"] for v in pairs)
    only_ref = sum(v[reference]["success"] and not v[method]["success"] for v in pairs)
    p = float(binomtest(only_m, only_m + only_ref).pvalue) if only_m + only_ref else 1.0
    return {"n": len(pairs), "only_method": only_m, "only_reference": only_ref, "sign_p": p,
            "p": p if len(pairs) >= MIN_PAIRS else None}


def _p(p) -> str:
    return "—" if p is None else ("< 0.001" if p < 0.001 else f"{p:.2g}")


def _p_is(p) -> str:
    """``p < 0.001`` or ``p = 0.031``."""
    return "p < 0.001" if p < 0.001 else f"p = {p:.2g}"


def paired_lines(records: list[dict], methods: list, reference: str, perturbation,
                 diffs: dict | None = None) -> list[str]:
    """Quality on the same episodes: each method against the reference on the (split, scene, trial)
    episodes both solved, per quality metric the mean difference (method - reference) with its 95 %
    bootstrap interval and the Wilcoxon signed-rank p."""
    diffs = diffs if diffs is not None else paired_differences(records, methods, reference, perturbation)
    others = [m for m in methods if m != reference]
    if not others:
        return []
    ms = quality_metrics()
    L = [f"## Paired quality against {reference} (the episodes both solved)", "",
         "| method | pairs both solved | " + " | ".join(f"Δ {m.label.rstrip(' ↑↓')} (p)" for m in ms) + " |",
         "|---|---|" + "---|" * len(ms)]
    for o in others:
        cells = []
        n = 0
        for m in ms:
            d = diffs[o, m.column]
            n = max(n, d["n"])
            cells.append("—" if d["mean"] is None else f"{fmt_interval(d['mean'], d['interval'], m.digits + 1)} ({_p(d['p'])})")
        L.append(f"| {o} | {n} | " + " | ".join(cells) + " |")
    return L + ["", f"Δ = the method's value minus {reference}'s on the same episodes (split, scene, trial) that both "
                "solved, with its 95 % bootstrap interval and the two-sided Wilcoxon signed-rank p (— below "
                f"{MIN_PAIRS} pairs, which cannot reach p < {ALPHA}).", ""]


def discordant_lines(records: list[dict], methods: list, reference: str, splits: list, perturbation) -> list[str]:
    """Success on the same episodes: per split, each method against the reference, the (scene, trial)
    pairs that one of the two solved and the other did not, and the exact two-sided sign test on
    them (McNemar's exact test: the concordant pairs carry no information on which succeeds more)."""
    others = [m for m in methods if m != reference]
    if not others:
        return []
    L = [f"## Paired success (each method against {reference}, {perturbation})", "",
         "| split | method | pairs | solved by it only | solved by the reference only | sign test p (two-sided) |",
         "|---|---|---|---|---|---|"]
    for sp in splits:
        for m in others:
            d = paired_success(records, m, reference, perturbation, sp)
            L.append(f"| {sp} | {m} | {d['n']} | {d['only_method']} | {d['only_reference']} | {d['sign_p']:.2g} |")
    return L + ["", "A p well below 0.05 is a difference in success the episodes show; near 1, none.", ""]


def winner_lines(records: list[dict], methods: list, reference: str, perturbation,
                 diffs: dict | None = None) -> list[str]:
    """Who wins where, only where a paired test says so: per metric, the methods better and worse
    than the reference at p < ALPHA on the same episodes, and those whose difference the episodes
    do not show."""
    diffs = diffs if diffs is not None else paired_differences(records, methods, reference, perturbation)
    others = [m for m in methods if m != reference]
    L = [f"## Who wins where (paired tests against {reference})", ""]
    if not others:
        return L + ["One method: nothing to compare.", ""]
    L += [f"A method is better or worse than {reference} on a metric only where the paired test on the "
          f"same episodes gives p < {ALPHA} (success: the sign test on the episodes one of the two solved; "
          "quality: the signed-rank test on those both solved); otherwise the difference is not shown by "
          "these episodes, whatever the means say.", ""]
    rows = [("success rate", "max", lambda o: paired_success(records, o, reference, perturbation),
             lambda d: d["only_method"] - d["only_reference"], lambda d: f"{d['only_method']}:{d['only_reference']} discordant")]
    for m in quality_metrics():
        # the direction is the median difference's, the one the signed-rank test weighs (an outlier
        # can turn the mean's sign)
        rows.append((m.wins, m.better, lambda o, m=m: diffs[o, m.column],
                     lambda d: d["median"], lambda d, m=m: f"median Δ {d['median']:+.{m.digits + 1}f}, n = {d['n']}"))
    for label, better, test, effect, show in rows:
        up, down, same, few = [], [], [], []
        for o in others:
            d = test(o)
            if d["p"] is None:
                few.append(o)
            elif d["p"] < ALPHA and effect(d):
                ((up if (effect(d) > 0) == (better == "max") else down)).append(f"{o} ({show(d)}, {_p_is(d['p'])})")
            else:
                same.append(o)
        parts = [f"better: {', '.join(up)}" if up else "", f"worse: {', '.join(down)}" if down else "",
                 f"no difference shown: {', '.join(same)}" if same else "",
                 f"too few paired episodes: {', '.join(few)}" if few else ""]
        L.append(f"- {label}: " + "; ".join(x for x in parts if x))
    return L + [""]


def rl_lines(records: list[dict], methods: list, perturbation) -> list[str]:
    """The deep-RL baselines' algorithm x control table (with their training runs) and the best
    control per algorithm (the paper's Table 1 rows)."""
    from grlsnam.methods import find

    kind = {r["method"]: r.get("method_kind", r["method"]) for r in records}   # variant name -> registry method
    rl = [m for m in methods if "deep-rl" in getattr(find(kind.get(m, m)), "report_sections", ())]
    if not rl:
        return []
    L = ["## Deep-RL baselines — algorithm × control (measured)", "",
         "| algorithm | control | success | SPL (all) | min clearance (m) | mapping ratio (%) | collisions | "
         "policy at env-step (of the run) | training wall (s) | normalised AUC | env-steps to 50 % |",
         "|---|---|---|---|---|---|---|---|---|---|---|"]
    best = {}
    for m in rl:
        a = aggregate(records, None, m, perturbation)
        tr = next((r.get("training") or {} for r in records if r["method"] == m and r.get("training")), {})
        se = tr.get("sample_efficiency") or {}
        algo, control = kind[m].split("-", 1)
        rate = [r["termination"] == "collision" for r in records if r["method"] == m and r.get("error") is None
                and (perturbation is None or r.get("perturbation") == perturbation)]
        cell = lambda col, d: fmt_interval(*measure(records, "all", m, perturbation, col), d)
        L.append(f"| {algo.upper()} | {control} | {cell('success_rate', 2)} (n = {a['episodes'] - a['errors']}) | "
                 f"{cell('spl_all', 2)} | {cell('min_clearance', 3)} | {cell('mapping_pct', 1)} | "
                 f"{rate_cell(sum(rate), len(rate))} | "
                 f"{(tr.get('best') or {}).get('timesteps', '—')} of {tr.get('timesteps', '—')} | {tr.get('wall_s', '—')} | "
                 f"{_fmt(se.get('normalised_auc'))} | "
                 f"{'—' if se.get('steps_to_50pct') is None else se['steps_to_50pct']} |")
        key = (a["success_rate"] or 0.0, a["spl_all"] or 0.0)
        if algo not in best or key > best[algo][0]:
            best[algo] = (key, m)
    means = []
    for m in rl:
        cs = [r["coefficients"] for r in records if r["method"] == m and r.get("coefficients")]
        if cs:
            means.append(f"- `{m}`: " + ", ".join(f"{k} {mean_cell([c[k] for c in cs], 2)}" for k in cs[0]))
    if means:
        L += ["", "Mean coefficients a `coeff` policy set (per episode, then over episodes, with the bootstrap interval over "
              "episodes; E.2: β 2, λ 1, α 1.5, "
              "μ 0.1, u_f 0):", "", *means]
    L += ["", "Each rate with its 95 % Wilson interval, each mean with its bootstrap interval. Min clearance and "
          "mapping ratio over successful runs (— where none succeeded); collisions: the share of episodes that ended "
          "in one. Training: the policy's own run (`grlsnam train-rl`, train scenes "
          "only): the shipped policy is the run's best evaluation on held-back train scenes, taken at the env-step "
          "shown; the sample-efficiency numbers of paper I.2 come from the same curve.", "",
          "Best control per algorithm (the paper's Table 1 rows): " +
          ", ".join(f"{a.upper()}: `{m}`" for a, (_, m) in best.items()) + "."]
    return L + [""]


THROUGH_CONTACT = " (through contact)"   # the suites' name for a policy run under the paper's Table 6 rule


def _through_contact(r: dict) -> bool:
    return bool((r.get("config") or {}).get("through_contact", False))


def table6_lines(records: list[dict], methods: list, perts: list, printed: bool = True) -> list[str]:
    """Table 6 as the paper counts it first (contacts counted, the run goes on: a policy's
    ``through_contact`` runs), the strict rule (the first contact ends the run) beside it, each rate
    with its 95 % Wilson interval and each mean with its bootstrap interval."""
    policies = list(dict.fromkeys(m.removesuffix(THROUGH_CONTACT) for m in methods))
    L = ["## Table 6 — robustness", "",
         "| policy | perturbation | success, paper's rule (%) | success, strict rule (%) | SPL (all), paper's rule | "
         "min clearance (m), paper's rule | contact events / episode, paper's rule | sensed-map penetrations | "
         "episodes (paper's / strict) |", "|---|---|---|---|---|---|---|---|---|"]
    for pol in policies:
        for p in perts:
            rs = [r for r in records if r["method"].removesuffix(THROUGH_CONTACT) == pol
                  and r.get("perturbation") == p and r.get("error") is None]
            paper = [r for r in rs if _through_contact(r)]
            strict = [r for r in rs if not _through_contact(r)]
            if not rs:
                continue
            cell = lambda group, f, d=2: mean_cell([r.get(f) for r in group], d) if group else "—"
            main = paper or strict
            L.append(f"| {pol} | {p} | {rate_cell(sum(r['success'] for r in paper), len(paper), 1, True)} | "
                     f"{rate_cell(sum(r['success'] for r in strict), len(strict), 1, True)} | "
                     f"{cell(paper, 'spl')} | "
                     f"{cell([r for r in main if r['success']], 'min_clearance', 3)} | "
                     f"{cell(paper, 'contact_events')} | "
                     f"{sum(r.get('sensed_penetrations', 0) for r in rs)} | {len(paper)} / {len(strict)} |")
    if printed:   # only where the suite is run on the paper's protocol
        L += ["", "**The paper's Table 6 (as printed):**", "", "| perturbation | success (%) | SPL | min clearance | "
              "collisions |", "|---|---|---|---|---|"]
        for row in PAPER_TABLE6:
            L.append("| " + " | ".join(str(v) for v in row) + " |")
    L += ["", "The paper's rule (its Table 6 way, a policy's `through contact` runs): a contact is counted and the run "
          "goes on, so success is reaching the goal at all. The strict rule: the first contact with the true map ends "
          "the episode. Intervals are 95 % (Wilson for rates, percentile bootstrap for means); SPL over every "
          "episode (a failure counts 0), clearance over the successful ones. Sensed-map penetrations: steps that "
          "began outside the sensed map and ended inside it, which the guarded step makes impossible (0).",
          "", "Levels here: (σ, k) = sensing noise σ (position jitter σ m, radius error ±σ, miss "
          "probability σ, 2σ false positives per query), a velocity perturbation of σ m/s per step, and "
          "damping scaled by k.", ""]
    return L


def safety_lines(records: list[dict]) -> list[str]:
    """What the conservative advancement held (the ring methods' records carry the counts)."""
    rs = [r for r in records if r.get("error") is None and "sensed_penetrations" in r]
    if not rs:
        return []
    pen = sum(r["sensed_penetrations"] for r in rs)
    unsensed = sum(r.get("true_contacts_unsensed", 0) for r in rs)
    contact = sum(1 for r in rs if r.get("collisions", 0) > 0)
    return ["## Contacts: sensed and true map", "",
            f"Over the {len(rs)} episodes of the ring methods: **{pen}** steps entered the sensed map (the guarded "
            f"step makes it impossible: it must read 0); {contact} episodes touched the true map, in "
            f"{unsensed} steps clear of the sensed map (an obstacle not yet sensed, or sensed in the wrong place); "
            f"{sum(r.get('sensed_overlaps', 0) for r in rs)} steps began inside a sensed estimate that a map update "
            f"had put on the ring; {sum(r.get('guarded_steps', 0) for r in rs)} steps were cut short "
            "(docs/physics.md, \"Conservative advancement\").", ""]


def summary_rows(records: list[dict]) -> list[dict]:
    methods = list(dict.fromkeys(r["method"] for r in records))
    splits = list(dict.fromkeys(r["split"] for r in records))
    perts = list(dict.fromkeys(r.get("perturbation", "nominal") for r in records))
    rows = []
    for p in perts:
        for m in methods:
            for s in splits + ([None] if len(splits) > 1 else []):
                row = aggregate(records, s, m, p)
                if row["episodes"]:
                    rows.append(row)
    return rows


def _fmt(v, nd=2):
    if v is None:
        return "—"
    return f"{v:.{nd}f}"


def _table(records, methods, perturbation, metrics, counts_after: str | None = None) -> list[str]:
    """A markdown table of the registry's ``metrics`` per method (all splits); ``counts_after``: a
    'successful / episodes' column after that metric's."""
    head = ["method"]
    for m in metrics:
        head.append(m.label)
        if m.column == counts_after:
            head.append("successful / episodes")
    L = ["| " + " | ".join(head) + " |", "|---|" + "---|" * (len(head) - 1)]
    for name in methods:
        a = aggregate(records, None, name, perturbation)
        cells = [name]
        for m in metrics:
            cells.append(fmt_interval(*measure(records, "all", name, perturbation, m.column), m.digits))
            if m.column == counts_after:
                cells.append(f"{a['successes']} / {a['episodes']}")
        L.append("| " + " | ".join(cells) + " |")
    return L + ["", "Each mean with its 95 % percentile-bootstrap interval, each rate with its Wilson interval."]


def write_tables(records: list[dict], out_dir, suite_name: str, command: str, reference: str | None = None,
                 paper_tables=()) -> list[dict]:
    """summary.csv and report.md of ``records``. ``reference``: the method the paired comparisons
    and "who wins" measure every other against (default: the first); ``paper_tables``: the paper's
    printed tables to show beside ours ("table1", "table6"), only for a suite run on the paper's
    protocol (``"paper_tables"`` in the suite)."""
    out = Path(out_dir)
    rows = summary_rows(records)
    tmp = out / "summary.csv.tmp"
    with open(tmp, "w", newline="") as fh:
        cols = columns()
        w = csv.DictWriter(fh, fieldnames=cols)
        w.writeheader()
        for r in rows:
            w.writerow({k: r[k] for k in cols})
    os.replace(tmp, out / "summary.csv")

    methods = list(dict.fromkeys(r["method"] for r in records))
    splits = list(dict.fromkeys(r["split"] for r in records))
    perts = list(dict.fromkeys(r.get("perturbation", "nominal") for r in records))
    nominal = perts[0]
    reference = reference if reference in methods else methods[0] if methods else None
    L = [f"# grlsnam evaluation: suite `{suite_name}`", "",
         f"Generated {datetime.datetime.now().isoformat(timespec='seconds')} on {platform.machine()} "
         f"({os.cpu_count()} cores) by `{command}`.",
         f"{len(records)} episodes ({sum(r.get('error') is not None for r in records)} errors); "
         f"splits: {', '.join(splits)}; methods: {', '.join(methods)}.", "",
         "SPL uses l = the shortest *feasible* path of the ring at its minimum scale on the true map, any-angle "
         "(a feasible straight line scores 1); `SPL (straight)` uses the straight line as the authors' code does, "
         "and `SPL bound` = straight line / l is what the shortest path the ring fits through scores by it (by the "
         "authors' SPL, which stops 0.30 m short of the goal, a ring that keeps clear can score at most l / (l − 0.30) "
         "times that). Quality columns are "
         "over successful runs only, as in the paper's Table 1. Definitions: `docs/metrics.md`.", ""]

    L += ["## Success rate per split", "", "| method | " + " | ".join(splits) + (" | all |" if len(splits) > 1 else " |"),
          "|---|" + "---|" * (len(splits) + (1 if len(splits) > 1 else 0))]
    for m in methods:
        groups = [aggregate(records, s, m, nominal) for s in splits]
        if len(splits) > 1:
            groups.append(aggregate(records, None, m, nominal))
        cells = [f"{rate_cell(a['successes'], a['episodes'] - a['errors'])} (n = {a['episodes'] - a['errors']})"
                 for a in groups]
        L.append(f"| {m} | " + " | ".join(cells) + " |")
    L += ["", "Each rate with its 95 % Wilson interval and the episodes behind it.", ""]

    L += ["## Table 1 — navigation quality (successful runs, all splits)", ""]
    L += _table(records, methods, nominal, table_metrics("table1"), counts_after="success_rate")
    L += ["", "`SPL (all episodes)` is SPL as Anderson et al. define it: the mean over every episode, a failed "
          "one counting 0."]
    L += ["", "**Table 1 under the authors' definitions** (measured here; success within 0.30 m of the goal, SPL and "
          "detour against the straight line, clearance of the robot centre to the obstacle surfaces, mapping ratio over "
          "a 0.1 m lattice of the obstacles' extent plus 2 m within 1 m of the centre; their successful runs):", ""]
    L += _table(records, methods, nominal, table_metrics("paper_table1"))
    L += ["", "Our mapping ratio is the sensed area over the whole world (our strips are narrow, so windows cover much "
          "of them); theirs counts a 1 m disc round the centre over the obstacles' extent plus 2 m, a larger area "
          "than the robot ever passes near. The two clearances differ by the ring's radius (ours measures its "
          "boundary).", "",
          ""]
    if "table1" in paper_tables:   # only where the suite is run on the paper's protocol
        L += ["**The paper's Table 1 (as printed; not measured here):**", "",
              "| method (paper) | SPL | detour | min clearance (m) | mapping ratio (%) |", "|---|---|---|---|---|"]
        for m, v in PAPER_TABLE1.items():
            L.append(f"| {m} | {v['spl']} | {v['detour']} | {v['min_clearance']} | {v['mapping_pct']} |")
        L.append("")

    L += rl_lines(records, methods, nominal)
    diffs = paired_differences(records, methods, reference, nominal)   # read by both sections
    L += paired_lines(records, methods, reference, nominal, diffs)
    L += discordant_lines(records, methods, reference, splits, nominal)
    L += winner_lines(records, methods, reference, nominal, diffs)

    if len(perts) > 1:
        L += table6_lines(records, methods, perts, printed="table6" in paper_tables)

    L += safety_lines(records)

    errs = [r for r in records if r.get("error")]
    if errs:
        L += ["## Errors", ""] + [f"- `{r['key']}`: {r['error']}" for r in errs[:20]] + [""]
    L += ["## Figures", "", "- `fig9_success.png`, `fig9_spl.png`, `fig9_clearance.png`, `fig9_smoothness.png`, "
          "`fig9_pareto.png` — Fig. 9 panels (ours), `fig9_spl_straight.png`, `fig9_clearance_centre.png` — the "
          "authors' definitions; every box per split", "- `fig8_rollouts.png` — one scene, every method, with "
          "termination and SPL (Fig. 8)",
          "- `fig10_trace.png` — one GRL-SNAM run (Fig. 10)", "- `fig4_field.png` — force fields (Fig. 4)", ""]
    tmp = out / "report.md.tmp"
    tmp.write_text("\n".join(L) + "\n")
    os.replace(tmp, out / "report.md")
    return rows
