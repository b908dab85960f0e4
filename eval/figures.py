"""Figures of an evaluation run (PNG): Fig. 9 panels, Fig. 8 rollouts, Fig. 10 trace, Fig. 4 field."""

from __future__ import annotations

import json
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from grlsnam.viz.render import draw_scene, save_figure  # noqa: E402

from .intervals import wilson  # noqa: E402
from .report import aggregate  # noqa: E402


def _methods(records):
    return list(dict.fromkeys(r["method"] for r in records))


# the Fig. 9 box plots: (record field, the success field of its population, label, file); ours and
# the authors' definitions (docs/metrics.md, "Both sets of definitions")
BOX_PANELS = (
    ("spl", "success", "SPL, shortest feasible path (successful runs)", "fig9_spl.png"),
    ("min_clearance", "success", "minimum clearance, ring boundary [m] (successful runs)", "fig9_clearance.png"),
    ("smoothness", "success", "heading change per metre [rad/m] (successful runs)", "fig9_smoothness.png"),
    ("paper_spl", "paper_success", "SPL, straight line (authors'; their successful runs)", "fig9_spl_straight.png"),
    ("paper_min_clearance", "paper_success", "minimum clearance, centre [m] (authors'; their successful runs)",
     "fig9_clearance_centre.png"),
)


def box_panel(records, methods, splits, key: str, ok_key: str, label: str, path: Path):
    """One box per method and split (the paper's Fig. 9 keeps test-id and test-ood apart), the
    episodes behind each box under it."""
    k = max(1, len(splits))
    w = 0.8 / k
    fig, ax = plt.subplots(figsize=(1.2 * len(methods) * max(1, 0.7 * k) + 2.5, 4.2))
    colours = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    counts = []
    for j, sp in enumerate(splits):
        data = [[r[key] for r in records if r["method"] == m and r["split"] == sp and r.get(ok_key)
                 and r.get(key) is not None] for m in methods]
        counts.append([len(d) for d in data])
        pos = np.arange(len(methods)) + (j - (k - 1) / 2) * w
        bp = ax.boxplot([d if d else [np.nan] for d in data], positions=pos, widths=0.85 * w, showfliers=True,
                        patch_artist=True, manage_ticks=False)
        for patch in bp["boxes"]:
            patch.set_facecolor(colours[j % len(colours)])
            patch.set_alpha(0.55)
        ax.plot([], [], "s", color=colours[j % len(colours)], alpha=0.55, label=sp)
    ns = ["/".join(str(c[i]) for c in counts) for i in range(len(methods))]
    ax.set_xticks(np.arange(len(methods)), [f"{m}\n(n={n})" for m, n in zip(methods, ns)], rotation=20, fontsize=8)
    ax.set_ylabel(label, fontsize=9)
    ax.set_title(label.split(" (")[0].split(" [")[0] + (" per split" if k > 1 else ""))
    if k > 1:
        ax.legend(loc="upper left", bbox_to_anchor=(1.0, 1.0), fontsize=8)
    save_figure(fig, path)


def fig9(records, out: Path):
    methods = _methods(records)
    splits = list(dict.fromkeys(r["split"] for r in records))
    ok = [r for r in records if r.get("error") is None]
    fig, ax = plt.subplots(figsize=(1.3 * len(methods) + 2, 4))
    w = 0.8 / max(1, len(splits))
    aggs = {(s, m): aggregate(ok, s, m) for s in splits for m in methods}
    for k, s in enumerate(splits):
        groups = [aggs[s, m] for m in methods]
        vals = [a["success_rate"] or 0.0 for a in groups]
        cis = [wilson(a["successes"], a["episodes"] - a["errors"]) or (v, v) for a, v in zip(groups, vals)]
        x = np.arange(len(methods)) + k * w
        ax.bar(x, vals, w, label=s, yerr=np.array([[v - lo for (lo, _), v in zip(cis, vals)],
                                                    [hi - v for (_, hi), v in zip(cis, vals)]]), capsize=2)
    ns = ["/".join(str(aggs[s, m]["episodes"] - aggs[s, m]["errors"]) for s in splits) for m in methods]
    ax.set_xticks(np.arange(len(methods)) + w * (len(splits) - 1) / 2, [f"{m}\n(n={n})" for m, n in zip(methods, ns)],
                  rotation=20, fontsize=8)
    ax.set_ylabel("success rate (95 % Wilson interval)")
    ax.set_ylim(0, 1.05)
    ax.legend(loc="upper left", bbox_to_anchor=(1.0, 1.0), fontsize=8)
    ax.set_title("Success per method and split")
    save_figure(fig, out / "fig9_success.png")
    for key, ok_key, label, fname in BOX_PANELS:
        box_panel(ok, methods, splits, key, ok_key, label, out / fname)
    fig, ax = plt.subplots(figsize=(6, 5))
    pts = []
    for m in methods:
        a = aggregate(ok, None, m)
        if a["spl_all"] is not None and a["min_clearance"] is not None:
            ax.scatter(a["min_clearance"], a["spl_all"], s=60)
            ax.annotate(f"{m} (n={a['episodes'] - a['errors']})", (a["min_clearance"], a["spl_all"]),
                        textcoords="offset points", xytext=(5, 5), fontsize=8)
            pts.append((a["min_clearance"], a["spl_all"]))
    if pts:
        p = np.array(sorted(pts, key=lambda v: -v[0]))
        front, best = [], -np.inf
        for c, s in p:
            if s > best:
                front.append((c, s))
                best = s
        f = np.array(front)
        ax.plot(f[:, 0], f[:, 1], "--", color="0.5", lw=1, label="Pareto front")
        ax.legend(fontsize=8)
    ax.set_xlabel("mean minimum clearance [m] (successful runs)")
    ax.set_ylabel("mean SPL (all runs)")
    ax.set_title("SPL vs clearance")
    save_figure(fig, out / "fig9_pareto.png")


def fig8(records, scene, split: str, index: int, out: Path):
    rs = [r for r in records if r["split"] == split and r["scene_index"] == index and r.get("trial", 0) == 0
          and r.get("error") is None]
    if not rs:
        return
    n = len(rs)
    cols = min(3, n)
    rows = int(np.ceil(n / cols))
    w, h = scene.size
    fig, axes = plt.subplots(rows, cols, figsize=(cols * (0.55 * w + 1), rows * (0.55 * h + 1)), squeeze=False)
    for ax, r in zip(axes.ravel(), rs):
        draw_scene(ax, scene, ring_start=False)
        t = np.asarray(r["trajectory"])
        ax.plot(t[:, 0], t[:, 1], color="tab:orange", lw=1.5)
        sp = "—" if r.get("spl") is None else f"{r['spl']:.2f}"
        ps = "—" if r.get("paper_spl") is None else f"{r['paper_spl']:.2f}"
        ax.set_title(f"{r['method']}: {r['termination']}\nSPL {sp} (straight line: {ps})", fontsize=9)
    for ax in axes.ravel()[n:]:
        ax.axis("off")
    fig.suptitle(f"{scene.name}: every method's rollout")
    save_figure(fig, out / "fig8_rollouts.png")


def fig10(trace_dir: Path, out: Path, dt: float = 0.03):
    from grlsnam.viz.render_nav import trace_figure

    files = sorted(trace_dir.glob("*.json")) if trace_dir.exists() else []
    if not files:
        return
    pick = next((f for f in files if "ood" in f.name), files[0])
    trace_figure(json.loads(pick.read_text()), out / "fig10_trace.png", dt)


def fig4(scene, out: Path):
    from grlsnam.viz.field import field_figure

    c = scene.start + 0.3 * (scene.goal - scene.start) / max(np.linalg.norm(scene.goal - scene.start), 1e-9) * 5
    field_figure(scene, out / "fig4_field.png", center=c, half=1.5, n=19)
