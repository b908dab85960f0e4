"""Matplotlib figures of scenes and ring rollouts (Agg backend, PNG output)."""

from __future__ import annotations

import os
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.collections import PatchCollection  # noqa: E402
from matplotlib.patches import Circle, Rectangle  # noqa: E402

from ..world.scene import Scene  # noqa: E402


def draw_scene(ax, scene: Scene, obstacle_color="0.35", path=None, ring_start=True):
    x0, y0, x1, y1 = scene.bounds
    ax.add_patch(Rectangle((x0, y0), x1 - x0, y1 - y0, fill=False, lw=1.5, ec="k"))
    if scene.occupancy is not None:
        occ = scene.occupancy
        ex = occ.extent
        ax.imshow(occ.grid, origin="lower", extent=(ex[0], ex[2], ex[1], ex[3]), cmap="Greys",
                  vmin=0, vmax=1.4, interpolation="nearest")
    if len(scene.obstacles):
        patches = [Circle((x, y), r) for x, y, r in scene.obstacles]
        ax.add_collection(PatchCollection(patches, fc=obstacle_color, ec="none", alpha=0.9))
    if path is not None:
        p = np.asarray(path)
        ax.plot(p[:, 0], p[:, 1], "-", color="tab:blue", lw=1.2, label="path")
    if ring_start:
        ax.add_patch(Circle(scene.start, scene.start_radius, fill=False, ec="tab:green", lw=1.2, ls="--"))
    ax.plot(*scene.start, "o", color="tab:green", ms=6, label="start")
    ax.plot(*scene.goal, "*", color="tab:red", ms=12, label="goal")
    ax.set_xlim(x0 - 0.1, x1 + 0.1)
    ax.set_ylim(y0 - 0.1, y1 + 0.1)
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")


def save_figure(fig, out) -> Path:
    """Save atomically (write a temporary file, then rename)."""
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_name(out.stem + ".tmp" + out.suffix)
    fig.savefig(tmp, dpi=120, bbox_inches="tight")
    plt.close(fig)
    os.replace(tmp, out)
    return out


def scene_figure(scene: Scene, out, path=None, title=None) -> Path:
    w, h = scene.size
    fig, ax = plt.subplots(figsize=(min(14, 1.2 * w + 1.5), min(10, 1.2 * h + 1.0)))
    draw_scene(ax, scene, path=path)
    ax.set_title(title or scene.name)
    ax.legend(loc="upper right", fontsize=8)
    return save_figure(fig, out)


def loss_curve_figure(steps, loss, val, out, val_task=None) -> Path:
    """Training's loss curve (``loss_curve.png``): the loss of each batch, its running mean when
    there are enough steps for one (a 1-step mean is the batch line itself, drawn over it), the
    held-out loss and, where the log has it, the held-out task objective J alone; a log y axis, the
    legend below the axes (inside, it covered the curves)."""
    steps, loss = np.asarray(steps), np.asarray(loss, dtype=np.float64)
    fig, ax = plt.subplots(figsize=(7, 4.2))
    ax.plot(steps, loss, color="tab:blue", lw=0.9, alpha=0.55, zorder=2, label="train (batch)")
    k = max(1, len(loss) // 30)
    if k > 1:
        ax.plot(steps[k - 1:], np.convolve(loss, np.ones(k) / k, mode="valid"), color="tab:orange", lw=1.6,
                zorder=3, label=f"train ({k}-step mean)")
    if val:
        vs, vl = zip(*val)
        ax.plot(vs, vl, "o-", color="tab:green", lw=1.5, ms=4, zorder=4,
                label="held-out loss (validation scenes, without the random L_multi)")
    if val_task:
        vs, vj = zip(*val_task)
        ax.plot(vs, vj, "s-", color="tab:red", lw=1.5, ms=4, zorder=5,
                label="held-out task objective J (the teacher's, nominal rollout)")
    ax.set_yscale("log")
    ax.set_xlabel("step")
    ax.set_ylabel("loss (task J + imitation terms + L_multi)")
    ax.legend(fontsize=8, loc="upper center", bbox_to_anchor=(0.5, -0.18), ncol=2, frameon=False)
    return save_figure(fig, out)
