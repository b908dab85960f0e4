"""Figures of a navigation episode of any method: the Fig. 7-style rollout, the Fig. 10-style trace,
and an animation (GIF) of the episode as it unfolded (:class:`EpisodeAnimation`, from
:class:`.episode_view.Timeline`)."""

from __future__ import annotations

import os
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.collections import PatchCollection  # noqa: E402
from matplotlib.lines import Line2D  # noqa: E402
from matplotlib.patches import Circle, Patch, Polygon, Rectangle  # noqa: E402

from .episode_view import Timeline, speed_words  # noqa: E402
from .render import draw_scene, save_figure  # noqa: E402
from ..world.scene import Scene  # noqa: E402

SENSED, UNSENSED = "0.25", "0.6"
RING, PATH, WINDOW, STAGE = "tab:green", "tab:orange", "tab:purple", "tab:blue"


def outside_legend(ax, handles=None, **kw):
    """A legend beside the axes (right of them), never over the data."""
    kw = {"fontsize": 7, "loc": "upper left", "bbox_to_anchor": (1.01, 1.0), "borderaxespad": 0.0, **kw}
    return ax.legend(handles=handles, **kw) if handles is not None else ax.legend(**kw)


def _legend_below(ax, handles, ncol=4):
    return ax.legend(handles=handles, fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.13), ncol=ncol,
                     frameon=False)


def _scene_handles():
    return [Line2D([], [], marker="o", ls="", color="tab:green", ms=6, label="start"),
            Line2D([], [], marker="*", ls="", color="tab:red", ms=10, label="goal")]


def _body_handle(tl: Timeline, color=RING):
    if tl.kind == "point":
        return Line2D([], [], marker="o", ms=4, color=color, ls="--", lw=1.0, label=tl.label)
    return Line2D([], [], color=color, lw=1.5, label=tl.label)


def rollout_figure(scene: Scene, episode: dict, out, max_rings: int = 14, robot: str = "disc",
                   timeline: Timeline | None = None) -> Path:
    """The whole episode in one figure: the final belief map over the true one, the stage frames,
    the path and the robot (the logged ring outlines, else its disc or the point's margin) at up to
    ``max_rings`` instants, the last one bold. The legend lists only what is drawn. ``timeline``:
    the episode's :class:`Timeline` when the caller has one already (built here otherwise)."""
    tl = timeline or Timeline(scene, episode, robot)
    w, h = scene.size
    fig, ax = plt.subplots(figsize=(min(14, 1.2 * w + 3.0), min(10, 1.2 * h + 1.2)))
    draw_scene(ax, scene, obstacle_color="none", ring_start=False)
    if len(scene.obstacles):
        for c in list(ax.collections):
            c.remove()
    handles = _scene_handles()
    sensed = tl.sensed(tl.end)
    if len(scene.obstacles):
        seen = [Circle((x, y), r) for (x, y, r), s in zip(scene.obstacles, sensed) if s]
        unseen = [Circle((x, y), r) for (x, y, r), s in zip(scene.obstacles, sensed) if not s]
        if seen:
            ax.add_collection(PatchCollection(seen, fc=SENSED, ec="none"))
            handles.append(Patch(fc=SENSED, label="sensed" if tl.senses else "obstacles (known from the start)"))
        if unseen:
            ax.add_collection(PatchCollection(unseen, fc="none", ec=UNSENSED, ls="--", lw=0.8))
            handles.append(Line2D([], [], ls="--", color=UNSENSED, label="never sensed"))
    for fr in tl.frames:
        ax.add_patch(Polygon(fr["corners"], closed=True, fill=False, ec=STAGE, lw=0.8, alpha=0.35))
        ax.plot(*fr["exit"], "x", color=STAGE, ms=5, alpha=0.6)
    if tl.frames:
        handles.append(Line2D([], [], color=STAGE, alpha=0.5, marker="x", label="stage frames and exits"))
    ax.plot(tl.traj[:, 0], tl.traj[:, 1], "-", color=PATH, lw=1.2)
    handles.append(Line2D([], [], color=PATH, lw=1.2, label="path"))
    if tl.kind == "ring":
        instants = [int(g["t"]) for g in tl.rings]
    else:
        instants = list(tl.step_of)
    idx = np.unique(np.linspace(0, len(instants) - 1, min(max_rings, len(instants))).astype(int))
    cmap = plt.get_cmap("viridis")
    for n, i in enumerate(idx):
        p = tl.outline(instants[i])
        p = np.vstack([p, p[:1]])
        last = n == len(idx) - 1
        ax.plot(p[:, 0], p[:, 1], color=cmap(n / max(1, len(idx) - 1)), lw=1.8 if last else 0.9,
                ls="--" if tl.kind == "point" else "-")
        if tl.kind == "point":
            ax.plot(*tl.center(instants[i]), ".", color=cmap(n / max(1, len(idx) - 1)), ms=3)
    handles.append(_body_handle(tl, cmap(0.5)))
    ax.set_title(f"{scene.name} [{episode.get('method', 'grlsnam')}]: {episode['termination']} after "
                 f"{episode['steps']} steps, mapping ratio {episode['mapping_ratio']:.2f}")
    outside_legend(ax, handles)
    return save_figure(fig, out)


def trace_figure(episode: dict, out, dt: float = 0.03) -> Path:
    log = episode["log"]
    t = np.asarray(log["t"]) * dt
    fig, axes = plt.subplots(4, 1, figsize=(11, 9), sharex=True)
    true_c = np.asarray(log["clearance_true"], dtype=float)
    sensed_c = np.asarray(log["clearance_sensed"], dtype=float)   # inf while nothing is sensed
    both = np.concatenate([true_c, sensed_c])
    top = min(2.0, max(0.5, float(np.nanmax(np.clip(np.where(np.isfinite(both), both, np.nan), None, 2.0))) + 0.1))
    axes[0].plot(t, true_c, label="clearance (true map)")
    clipped = bool(np.any(~np.isfinite(sensed_c) | (sensed_c > top)))
    axes[0].plot(t, np.clip(np.where(np.isfinite(sensed_c), sensed_c, top), None, top), lw=0.8, alpha=0.7,
                 label="clearance (sensed map)" + (f", drawn at {top:.2f} m above it" if clipped else ""))
    axes[0].axhline(0.15, color="0.5", ls=":", lw=1, label="m_safe")
    axes[0].axhline(0, color="k", lw=0.8)
    axes[0].set_ylabel("clearance [m]")
    axes[0].set_ylim(-0.05, top * 1.04)

    def values(key):  # None (not logged) -> NaN
        return np.array([np.nan if v is None else v for v in log[key]], dtype=float)

    axes[1].plot(t, values("f_goal"), label="|F_goal|")
    axes[1].plot(t, values("f_barrier"), label="|F_barrier| (+bulk, friction)")
    axes[1].set_ylabel("force [N]")
    axes[2].plot(t, log["beta"], label="beta")
    axes[2].plot(t, log["lam"], label="lambda")
    axes[2].plot(t, values("alpha_mean"), label="mean active alpha")
    axes[2].plot(t, log["mu"], label="mu")
    axes[2].plot(t, log["port"], lw=0.8, label="port u_f")
    axes[2].set_ylabel("weights")
    axes[3].plot(t, log["scale"], color="tab:purple", label="scale s")
    axes[3].plot(t, log["speed"], color="tab:green", label="speed [m/s]")
    axes[3].set_ylabel("scale / speed")
    axes[3].set_xlabel("time [s]")
    for ax in axes:   # beside the panels: a legend inside one covered its curves
        outside_legend(ax)
    fig.suptitle(f"{episode['scene']}: clearance, forces and adapted weights")
    return save_figure(fig, out)


class EpisodeAnimation:
    """One figure whose artists :meth:`draw` moves to step t: the true map (dashed: not sensed yet)
    and the belief map as it grew (filled), the sensing window, the current stage frame and exit
    (earlier exits faint), the path so far, the robot, a time stamp and a legend."""

    def __init__(self, scene: Scene, timeline: Timeline, title: str, dpi: int = 80):
        self.scene, self.tl = scene, timeline
        w, h = scene.size
        self.fig, ax = plt.subplots(figsize=(min(12, 1.0 * w + 1.5), min(8, 1.0 * h + 2.0)), dpi=dpi)
        self.ax = ax
        draw_scene(ax, scene, obstacle_color="none", ring_start=False)
        for c in list(ax.collections) + list(ax.images):   # the map is drawn below, as sensed
            c.remove()
        handles = _scene_handles()
        occ = scene.occupancy
        self.raster = None
        if occ is not None:
            ex = occ.extent
            extent = (ex[0], ex[2], ex[1], ex[3])
            ax.imshow(np.where(occ.grid, 0.3, 0.0), origin="lower", extent=extent, cmap="Greys", vmin=0, vmax=1,
                      interpolation="nearest", zorder=0)
            self.raster = ax.imshow(np.zeros(occ.grid.shape + (4,)), origin="lower", extent=extent,
                                    interpolation="nearest", zorder=1)
        self.circles = None
        if len(scene.obstacles):
            ax.add_collection(PatchCollection([Circle((x, y), r) for x, y, r in scene.obstacles], fc="none",
                                              ec=UNSENSED, ls="--", lw=0.8, zorder=1))
            self.circles = PatchCollection([Circle((x, y), r) for x, y, r in scene.obstacles], ec="none", zorder=2)
            ax.add_collection(self.circles)
        if len(scene.obstacles) or occ is not None:   # the legend lists only what is drawn
            if timeline.senses:
                if len(scene.obstacles):
                    handles.append(Line2D([], [], ls="--", color=UNSENSED, label="true map, not sensed yet"))
                if occ is not None:
                    handles.append(Patch(fc="0.75", label="true raster, not sensed yet"))
                handles.append(Patch(fc=SENSED, label="belief map (sensed by then)"))
            else:
                handles.append(Patch(fc=SENSED, label="belief map (the true map: planned on it)"))
        self.window = Rectangle((0, 0), 0, 0, fill=False, ec=WINDOW, lw=1.2, ls="-", zorder=4, visible=False)
        ax.add_patch(self.window)
        if timeline.senses:
            handles.append(Line2D([], [], color=WINDOW, lw=1.2, label="sensing window"))
        self.stage = Polygon(np.zeros((4, 2)), closed=True, fill=False, ec=STAGE, lw=0.9, alpha=0.6, zorder=3,
                             visible=False)
        ax.add_patch(self.stage)
        (self.exit,) = ax.plot([], [], "x", color=STAGE, ms=8, mew=2, zorder=5)
        (self.past_exits,) = ax.plot([], [], "x", color=STAGE, ms=5, alpha=0.35, zorder=5)
        if timeline.frames:
            handles.append(Line2D([], [], color=STAGE, marker="x", lw=0.9, label="stage frame and exit"))
        (self.trail,) = ax.plot([], [], color=PATH, lw=1.0, zorder=5)
        handles.append(Line2D([], [], color=PATH, lw=1.0, label="path so far"))
        self.robot = Polygon(np.zeros((3, 2)), closed=True, fill=False, ec=RING, lw=1.6, zorder=6,
                             ls="--" if timeline.kind == "point" else "-")
        ax.add_patch(self.robot)
        (self.dot,) = ax.plot([], [], "o", color=RING, ms=3, zorder=7)
        handles.append(_body_handle(timeline))
        self.clock = ax.text(0.01, 0.98, "", transform=ax.transAxes, va="top", ha="left", fontsize=10,
                             family="monospace", zorder=8, bbox=dict(fc="white", ec="0.7", alpha=0.85))
        self.legend = _legend_below(ax, handles)
        ax.set_title(title, fontsize=9)
        self.fig.tight_layout()
        # blitting: the static figure is drawn once, each frame redraws only what moves
        self.moving = [a for a in (self.raster, self.circles, self.stage, self.past_exits, self.exit, self.window,
                                   self.trail, self.robot, self.dot, self.clock) if a is not None]
        for a in self.moving:
            a.set_animated(True)
        self.fig.canvas.draw()
        self.background = self.fig.canvas.copy_from_bbox(self.fig.bbox)

    def draw(self, t: int) -> "EpisodeAnimation":
        tl = self.tl
        if self.circles is not None:
            s = tl.sensed(t)
            fc = np.zeros((len(s), 4))
            fc[s] = matplotlib.colors.to_rgba(SENSED)
            self.circles.set_facecolor(fc)
        if self.raster is not None:
            known = tl.known_occupied(t)
            rgba = np.zeros(known.shape + (4,))
            rgba[known] = matplotlib.colors.to_rgba(SENSED)
            self.raster.set_data(rgba)
        win = tl.window(t)
        self.window.set_visible(win is not None)
        if win is not None:
            cx, cy, half = win
            self.window.set_xy((cx - half, cy - half))
            self.window.set_width(2 * half)
            self.window.set_height(2 * half)
        frame, past = tl.stage(t)
        self.stage.set_visible(frame is not None)
        if frame is not None:
            self.stage.set_xy(np.asarray(frame["corners"]))
            self.exit.set_data([frame["exit"][0]], [frame["exit"][1]])
        else:
            self.exit.set_data([], [])
        past = np.asarray(past).reshape(-1, 2)
        self.past_exits.set_data(past[:, 0], past[:, 1])
        k = tl.index(t) + 1
        self.trail.set_data(tl.traj[:k, 0], tl.traj[:k, 1])
        self.robot.set_xy(tl.outline(t))
        if tl.kind == "point":
            c = tl.center(t)
            self.dot.set_data([c[0]], [c[1]])
        self.clock.set_text(f"t = {t * tl.dt:.1f} s")
        self.t = t
        return self

    def rgb(self) -> np.ndarray:
        """The frame drawn by the last :meth:`draw` (H, W, 3)."""
        canvas = self.fig.canvas
        canvas.restore_region(self.background)
        for a in self.moving:
            self.ax.draw_artist(a)
        return np.asarray(canvas.buffer_rgba())[..., :3].copy()

    def close(self):
        plt.close(self.fig)


def episode_title(scene: Scene, episode: dict, speed: float) -> str:
    return (f"{scene.name} [{episode.get('method', '?')}]: {episode.get('termination', '?')} after "
            f"{episode.get('steps', '?')} steps ({float(episode.get('steps', 0)) * scene.robot.dt:.1f} s), "
            f"{speed_words(speed)}")


def rollout_gif(scene: Scene, episode: dict, out, speed: float = 1.0, robot: str = "disc",
                max_frames: int = 300, dpi: int = 80, timeline: Timeline | None = None) -> Path:
    """The episode as a GIF at ``speed`` x real time (each frame lasts its steps' dt / speed; the
    title states the speed-up the frames really give), for any method's record. ``timeline`` as in
    :func:`rollout_figure`."""
    from PIL import Image

    tl = timeline or Timeline(scene, episode, robot)
    steps, ms, real = tl.plan(speed, max_frames)
    anim = EpisodeAnimation(scene, tl, episode_title(scene, episode, real), dpi=dpi)
    try:
        frames = [Image.fromarray(anim.draw(t).rgb()) for t in steps]
    finally:
        anim.close()
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_name(out.stem + ".tmp.gif")
    try:
        frames[0].save(tmp, save_all=True, append_images=frames[1:], duration=ms, loop=0)
        os.replace(tmp, out)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    return out
