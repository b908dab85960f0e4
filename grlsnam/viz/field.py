"""Fig. 4: the goal force F_g, the barrier force F_bs and their composition beta F_g + alpha F_bs,
evaluated by the Warp force kernel for a ring centred at each point of a grid (one robot per
grid point, all in one batched launch)."""

from __future__ import annotations

import numpy as np

from .. import physics as ph
from ..world.scene import Scene


def force_field(scene: Scene, center=None, half: float = 1.5, n: int = 21, beta: float = 2.0, alpha: float = 1.5,
                goal=None):
    """Returns (X, Y, F_goal, F_barrier, F_total) on an n x n grid around ``center``; grid points
    inside obstacles get NaN."""
    center = np.asarray(scene.start if center is None else center, dtype=np.float64)
    goal = np.asarray(scene.goal if goal is None else goal, dtype=np.float64)
    xs = np.linspace(center[0] - half, center[0] + half, n)
    ys = np.linspace(center[1] - half, center[1] + half, n)
    X, Y = np.meshgrid(xs, ys)
    pts = np.stack([X.ravel(), Y.ravel()], 1)
    model = ph.RingModel(scene.robot)
    near = scene.obstacles[np.linalg.norm(scene.obstacles[:, :2] - center, axis=1) - scene.obstacles[:, 2]
                           < half * 1.5 + 1.0] if len(scene.obstacles) else np.zeros((0, 3))
    rasters, ids = None, None
    if scene.occupancy is not None:
        occ = scene.occupancy
        rasters, ids = [(scene.raster_sdf(), occ.origin, occ.resolution)], [0] * len(pts)
    world = ph.RingWorld.build(model, [near] * len(pts), rasters, ids)
    st = ph.RingState.zeros(model, len(pts)).assign(center=pts)
    out = []
    for b_w, a_w in ((beta, 0.0), (0.0, alpha), (beta, alpha)):
        ctrl = ph.RingControls.constant(model, len(pts), world.n_max, goal=goal, beta=b_w, alpha=a_w, lam=0.0)
        scratch = ph.StepScratch.zeros(model, len(pts))
        ph.launch_forces(model, world, st, ctrl, scratch)
        out.append(scratch.f_center.numpy().astype(np.float64).reshape(n, n, 2))
    d, _ = scene.signed_distance(pts) if (len(scene.obstacles) or scene.occupancy is not None) else (np.full(len(pts), np.inf), None)
    inside = (d < 0).reshape(n, n)
    for f in out:
        f[inside] = np.nan
    return X, Y, out[0], out[1], out[2]


def field_figure(scene: Scene, out, center=None, half: float = 1.5, n: int = 21):
    import matplotlib.pyplot as plt

    from .render import draw_scene, save_figure

    X, Y, fg, fb, ft = force_field(scene, center, half, n)
    fig, axes = plt.subplots(1, 3, figsize=(15, 5))
    for ax, f, title in zip(axes, (fg, fb, ft), ("goal force beta F_g", "barrier force alpha F_bs",
                                                 "composition beta F_g + alpha F_bs")):
        draw_scene(ax, scene, ring_start=False)
        mag = np.linalg.norm(f, axis=-1)
        scale = np.nanpercentile(mag, 90) if np.isfinite(mag).any() else 1.0
        u = f / np.maximum(scale, 1e-9)
        ax.quiver(X, Y, u[..., 0], u[..., 1], mag, cmap="viridis", angles="xy", scale_units="xy",
                  scale=1 / (2 * half / n), width=0.004)
        ax.set_xlim(X.min() - 0.1, X.max() + 0.1)
        ax.set_ylim(Y.min() - 0.1, Y.max() + 0.1)
        ax.set_title(title)
    fig.suptitle(f"{scene.name}: Hamiltonian force field at the ring centre (Fig. 4)")
    return save_figure(fig, out)
