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
from grlsnam.navigation.metrics import mean_finite, summarize_group, table_metrics

from .intervals import fmt_interval, mean_cell, measure, rate_cell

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


def episodes_by_pair(records: list[dict], split: str, perturbation) -> dict:
    """The error-free records of one split (and perturbation, unless None) by (scene, trial), then
    by method: the pairing of the paired tables."""
    by = {}
    for r in records:
        if r["split"] == split and r.get("error") is None and (perturbation is None or r.get("perturbation") == perturbation):
            by.setdefault((r["scene_index"], r["trial"]), {})[r["method"]] = r
    return by


def paired_lines(records: list[dict], methods: list, splits: list, perturbation) -> list[str]:
    """Quality on the same episodes: per split, the (scene, trial) pairs every method solved."""
    if len(methods) < 2:
        return []
    L = ["## Paired comparison (the episodes every method solved)", "",
         "| split | method | episodes | SPL | min clearance (m) | steps | time to goal (s) |", "|---|---|---|---|---|---|---|"]
    for sp in splits:
        by = episodes_by_pair(records, sp, perturbation)
        both = [v for v in by.values() if all(m in v and v[m]["success"] for m in methods)]
        for m in methods:
            rs = [v[m] for v in both]
            L.append(f"| {sp} | {m} | {len(rs)} | {_fmt(mean_finite([r['spl'] for r in rs]), 3)} | "
                     f"{_fmt(mean_finite([r['min_clearance'] for r in rs]), 4)} | {_fmt(mean_finite([r['steps'] for r in rs]), 0)} | "
                     f"{_fmt(mean_finite([r['time_s'] for r in rs]), 1)} |")
    return L + [""]


def discordant_lines(records: list[dict], methods: list, splits: list, perturbation) -> list[str]:
    """Success on the same episodes: per split, each method against the first, the (scene, trial)
    pairs that one of the two solved and the other did not, and the exact two-sided sign test on
    them (McNemar's exact test: the concordant pairs carry no information on which succeeds more)."""
    if len(methods) < 2:
        return []
    from scipy.stats import binomtest

    ref = methods[0]
    L = [f"## Paired success (each method against {ref}, {perturbation})", "",
         "| split | method | pairs | solved by it only | solved by the reference only | sign test p (two-sided) |",
         "|---|---|---|---|---|---|"]
    for sp in splits:
        by = episodes_by_pair(records, sp, perturbation)
        for m in methods[1:]:
            pairs = [v for v in by.values() if m in v and ref in v]
            only_m = sum(v[m]["success"] and not v[ref]["success"] for v in pairs)
            only_ref = sum(v[ref]["success"] and not v[m]["success"] for v in pairs)
            p = binomtest(only_m, only_m + only_ref).pvalue if only_m + only_ref else 1.0
            L.append(f"| {sp} | {m} | {len(pairs)} | {only_m} | {only_ref} | {p:.2g} |")
    return L + ["", "A p well below 0.05 is a difference in success the episodes show; near 1, none.", ""]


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
        L.append(f"| {algo.upper()} | {control} | {_fmt(a['success_rate'])} | {_fmt(a['spl_all'])} | "
                 f"{_fmt(a['min_clearance'], 3)} | {_fmt(a['mapping_pct'], 1)} | {_fmt(mean_finite(rate))} | "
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
            means.append(f"- `{m}`: " + ", ".join(f"{k} {np.mean([c[k] for c in cs]):.2f}" for k in cs[0]))
    if means:
        L += ["", "Mean coefficients a `coeff` policy set (per episode, then over episodes; E.2: β 2, λ 1, α 1.5, "
              "μ 0.1, u_f 0):", "", *means]
    L += ["", "Min clearance and mapping ratio over successful runs (— where none succeeded); collisions: the "
          "share of episodes that ended in one. Training: the policy's own run (`grlsnam train-rl`, train scenes "
          "only): the shipped policy is the run's best evaluation on held-back train scenes, taken at the env-step "
          "shown; the sample-efficiency numbers of paper I.2 come from the same curve.", "",
          "Best control per algorithm (the paper's Table 1 rows): " +
          ", ".join(f"{a.upper()}: `{m}`" for a, (_, m) in best.items()) + "."]
    return L + [""]


THROUGH_CONTACT = " (through contact)"   # the suites' name for a policy run under the paper's Table 6 rule


def _through_contact(r: dict) -> bool:
    return bool((r.get("config") or {}).get("through_contact", False))


def table6_lines(records: list[dict], methods: list, perts: list) -> list[str]:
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
    L += ["", "**The paper's Table 6 (as printed):**", "", "| perturbation | success (%) | SPL | min clearance | collisions |",
          "|---|---|---|---|---|"]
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


def write_tables(records: list[dict], out_dir, suite_name: str, command: str) -> list[dict]:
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
    L = [f"# grlsnam evaluation: suite `{suite_name}`", "",
         f"Generated {datetime.datetime.now().isoformat(timespec='seconds')} on {platform.machine()} "
         f"({os.cpu_count()} cores) by `{command}`.",
         f"{len(records)} episodes ({sum(r.get('error') is not None for r in records)} errors); "
         f"splits: {', '.join(splits)}; methods: {', '.join(methods)}.", "",
         "SPL uses l = the shortest *feasible* path of the ring on the true map (deformable A* without "
         "penalty); `SPL (straight)` uses the straight line as the authors' code does. Quality columns are "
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
          "**The paper's Table 1 (as printed; not measured here):**", "",
          "| method (paper) | SPL | detour | min clearance (m) | mapping ratio (%) |", "|---|---|---|---|---|"]
    for m, v in PAPER_TABLE1.items():
        L.append(f"| {m} | {v['spl']} | {v['detour']} | {v['min_clearance']} | {v['mapping_pct']} |")
    L.append("")

    L += rl_lines(records, methods, nominal)
    L += paired_lines(records, methods, splits, nominal)
    L += discordant_lines(records, methods, splits, nominal)

    # honest reading: which method is best on each column (ours)
    L += ["## Who wins where (our measurements)", "",
          "Quality columns average only the successful runs, so a method that succeeds rarely is judged on its "
          "easiest scenes; read them with the success column.", ""]
    aggs = {m: aggregate(records, None, m, nominal) for m in methods}
    for metric in registry.SUMMARY_METRICS:
        if not metric.better:
            continue
        col, better, label = metric.column, max if metric.better == "max" else min, metric.wins
        vals = {m: a[col] for m, a in aggs.items() if a[col] is not None}
        if not vals:
            continue
        best = better(vals, key=vals.get)
        g = vals.get("grlsnam")
        note = "" if best == "grlsnam" or g is None else f" (GRL-SNAM: {_fmt(g, 3)})"
        L.append(f"- best {label}: **{best}** ({_fmt(vals[best], 3)}){note}")
    L.append("")

    if len(perts) > 1:
        L += table6_lines(records, methods, perts)

    L += safety_lines(records)

    errs = [r for r in records if r.get("error")]
    if errs:
        L += ["## Errors", ""] + [f"- `{r['key']}`: {r['error']}" for r in errs[:20]] + [""]
    L += ["## Figures", "", "- `fig9_success.png`, `fig9_spl.png`, `fig9_clearance.png`, `fig9_smoothness.png`, "
          "`fig9_pareto.png` — Fig. 9 panels", "- `fig8_rollouts.png` — one scene, every method (Fig. 8)",
          "- `fig10_trace.png` — one GRL-SNAM run (Fig. 10)", "- `fig4_field.png` — force fields (Fig. 4)", ""]
    tmp = out / "report.md.tmp"
    tmp.write_text("\n".join(L) + "\n")
    os.replace(tmp, out / "report.md")
    return rows
