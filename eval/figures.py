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
    for key, label, fname in (("spl", "SPL (successful runs)", "fig9_spl.png"),
                              ("min_clearance", "minimum clearance [m] (successful runs)", "fig9_clearance.png"),
                              ("smoothness", "heading change per metre [rad/m] (successful runs)", "fig9_smoothness.png")):
        data = [[r[key] for r in ok if r["method"] == m and r["success"] and r.get(key) is not None] for m in methods]
        fig, ax = plt.subplots(figsize=(1.3 * len(methods) + 2, 4))
        ax.boxplot([d if d else [np.nan] for d in data], showfliers=True)
        ax.set_xticks(np.arange(1, len(methods) + 1), [f"{m}\n(n={len(d)})" for m, d in zip(methods, data)], rotation=20)
        ax.set_ylabel(label)
        ax.set_title(label.split(" (")[0])
        save_figure(fig, out / fname)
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
        ax.set_title(f"{r['method']}: {r['termination']}", fontsize=9)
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
