"""Figures of a navigation episode: Fig. 7-style rollout, Fig. 10-style trace, an optional GIF."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.collections import PatchCollection  # noqa: E402
from matplotlib.patches import Circle, Polygon  # noqa: E402

from .render import draw_scene, save_figure  # noqa: E402
from ..world.scene import Scene  # noqa: E402


def _draw_obstacles_by_sensing(ax, scene: Scene, sensed_mask):
    sensed_mask = np.asarray(sensed_mask, dtype=bool) if len(scene.obstacles) else np.zeros(0, bool)
    if len(scene.obstacles):
        seen = [Circle((x, y), r) for (x, y, r), s in zip(scene.obstacles, sensed_mask) if s]
        unseen = [Circle((x, y), r) for (x, y, r), s in zip(scene.obstacles, sensed_mask) if not s]
        ax.add_collection(PatchCollection(seen, fc="0.25", ec="none", label="sensed"))
        ax.add_collection(PatchCollection(unseen, fc="none", ec="0.6", ls="--", lw=0.8))


def rollout_figure(scene: Scene, episode: dict, out, max_rings: int = 14) -> Path:
    w, h = scene.size
    fig, ax = plt.subplots(figsize=(min(14, 1.2 * w + 1.5), min(10, 1.2 * h + 1.2)))
    draw_scene(ax, scene, obstacle_color="none", ring_start=False)
    if len(scene.obstacles):
        for c in list(ax.collections):
            c.remove()
    _draw_obstacles_by_sensing(ax, scene, episode.get("sensed_true_obstacles", [True] * len(scene.obstacles)))
    for k, fr in enumerate(episode.get("stage_frames", [])):
        ax.add_patch(Polygon(fr["corners"], closed=True, fill=False, ec="tab:blue", lw=0.8, alpha=0.35))
        ax.plot(*fr["exit"], "x", color="tab:blue", ms=5, alpha=0.6)
    traj = np.asarray(episode["trajectory"])
    ax.plot(traj[:, 0], traj[:, 1], "-", color="tab:orange", lw=1.2, label="path")
    rings = episode.get("rings", [])
    if rings:
        idx = np.unique(np.linspace(0, len(rings) - 1, min(max_rings, len(rings))).astype(int))
        cmap = plt.get_cmap("viridis")
        for n, i in enumerate(idx):
            p = np.asarray(rings[i]["points"])
            p = np.vstack([p, p[:1]])
            ax.plot(p[:, 0], p[:, 1], color=cmap(n / max(1, len(idx) - 1)), lw=1.0)
    ax.plot([], [], ls="--", color="0.6", label="never sensed")
    ax.plot([], [], color="tab:blue", alpha=0.5, label="stage frames")
    ax.set_title(f"{scene.name} [{episode.get('method', 'grlsnam')}]: {episode['termination']} after "
                 f"{episode['steps']} steps, mapping ratio {episode['mapping_ratio']:.2f}")
    ax.legend(loc="upper right", fontsize=7)
    return save_figure(fig, out)


def trace_figure(episode: dict, out, dt: float = 0.03) -> Path:
    log = episode["log"]
    t = np.asarray(log["t"]) * dt
    fig, axes = plt.subplots(4, 1, figsize=(9, 9), sharex=True)
    axes[0].plot(t, log["clearance_true"], label="clearance (true map)")
    axes[0].plot(t, log["clearance_sensed"], lw=0.8, alpha=0.7, label="clearance (sensed map)")
    axes[0].axhline(0.15, color="0.5", ls=":", lw=1, label="m_safe")
    axes[0].axhline(0, color="k", lw=0.8)
    axes[0].set_ylabel("clearance [m]")
    axes[0].set_ylim(-0.05, min(2.0, max(0.5, np.nanmax(np.clip(log["clearance_true"], None, 2.0)) + 0.1)))
    axes[0].legend(fontsize=7, loc="upper right")
    def values(key):  # None (not logged) -> NaN
        return np.array([np.nan if v is None else v for v in log[key]], dtype=float)

    axes[1].plot(t, values("f_goal"), label="|F_goal|")
    axes[1].plot(t, values("f_barrier"), label="|F_barrier| (+bulk, friction)")
    axes[1].set_ylabel("force [N]")
    axes[1].legend(fontsize=7, loc="upper right")
    axes[2].plot(t, log["beta"], label="beta")
    axes[2].plot(t, log["lam"], label="lambda")
    axes[2].plot(t, values("alpha_mean"), label="mean active alpha")
    axes[2].plot(t, log["mu"], label="mu")
    axes[2].plot(t, log["port"], lw=0.8, label="port u_f")
    axes[2].set_ylabel("weights")
    axes[2].legend(fontsize=7, loc="upper right", ncol=3)
    axes[3].plot(t, log["scale"], color="tab:purple", label="scale s")
    axes[3].plot(t, log["speed"], color="tab:green", label="speed [m/s]")
    axes[3].set_ylabel("scale / speed")
    axes[3].set_xlabel("time [s]")
    axes[3].legend(fontsize=7, loc="upper right")
    fig.suptitle(f"{episode['scene']}: clearance, forces and adapted weights")
    return save_figure(fig, out)


def rollout_gif(scene: Scene, episode: dict, out, fps: int = 12) -> Path:
    from matplotlib.animation import FuncAnimation, PillowWriter

    rings = episode.get("rings", [])
    w, h = scene.size
    fig, ax = plt.subplots(figsize=(min(12, 1.0 * w + 1.5), min(8, 1.0 * h + 1.2)))
    draw_scene(ax, scene, ring_start=False)
    traj = np.asarray(episode["trajectory"])
    (line,) = ax.plot([], [], color="tab:green", lw=1.5)
    (trail,) = ax.plot([], [], color="tab:orange", lw=1.0)

    def frame(i):
        p = np.asarray(rings[i]["points"])
        p = np.vstack([p, p[:1]])
        line.set_data(p[:, 0], p[:, 1])
        k = min(len(traj), rings[i]["t"] + 1)
        trail.set_data(traj[:k, 0], traj[:k, 1])
        return line, trail

    anim = FuncAnimation(fig, frame, frames=len(rings), blit=True)
    out = Path(out)
    tmp = out.with_name(out.stem + ".tmp.gif")
    anim.save(tmp, writer=PillowWriter(fps=fps))
    plt.close(fig)
    tmp.replace(out)
    return out
