"""Physics demo (`grlsnam demo`): a ring driven only by a goal force
squeezes through a doorway narrower than its rest diameter.

The ring feels the goal attraction beta ||c - x_g||^2, the IPC barrier of the door posts and
its own deformation energies; no planner, no adaptation. It writes ``rollout.png`` (ring
outlines along the way) and ``trace.png`` (scale, clearance and energies over time) plus a
``demo.json`` summary.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from tqdm import tqdm

from . import jsonio
from . import physics as ph
from .world.scene import Scene


def doorway_scene(gap: float = 0.5, post_radius: float = 0.2) -> Scene:
    """A 4.4 x 2.4 m room split by a wall of circles at x = 2.2 with one opening of width ``gap``."""
    circles = []
    yc, x = 1.2, 2.2
    lo, hi = yc - gap / 2 - post_radius, yc + gap / 2 + post_radius
    for y in np.arange(lo, -0.3, -1.2 * post_radius):
        circles.append([x, y, post_radius])
    for y in np.arange(hi, 2.7, 1.2 * post_radius):
        circles.append([x, y, post_radius])
    return Scene("doorway", [0, 0, 4.4, 2.4], [0.7, 1.2], [3.7, 1.2], np.array(circles))


def run_squeeze(scene: Scene, steps: int = 900, beta: float = 2.0, alpha: float = 1.5, lam: float = 1.0,
                record_every: int = 1, progress: bool = True) -> dict:
    """Integrate the ring from the scene's start under the goal force; returns the time series."""
    model = ph.RingModel(scene.robot)
    world = ph.RingWorld.build(model, [scene.circles_for_physics()])
    controls = ph.RingControls.constant(model, 1, world.n_max, goal=scene.goal, beta=beta, lam=lam,
                                        alpha=alpha, mu=0.1)
    sim = ph.RingSimulator(model, world, controls)
    sim.state.assign(center=scene.start.reshape(1, 2))
    rec = {k: [] for k in ("t", "center", "scale", "clearance", "hamiltonian", "barrier", "bulk", "area")}
    outlines = []
    for k in tqdm(range(steps + 1), desc="squeeze demo", disable=not progress, unit="step"):
        if k % record_every == 0 or k == steps:
            st = sim.state
            e = ph.energies(model, world, st, controls)
            rec["t"].append(k * scene.robot.dt)
            rec["center"].append(st.center.numpy()[0].tolist())
            rec["scale"].append(float(st.scale.numpy()[0]))
            rec["clearance"].append(float(ph.min_clearance(model, world, st)[0]))
            rec["hamiltonian"].append(float(e["hamiltonian"][0]))
            rec["barrier"].append(float(e["barrier"][0]))
            rec["bulk"].append(float(e["bulk"][0]))
            rec["area"].append(float(e["area"][0]))
            outlines.append(ph.batch_ring_samples(model, st)[0])
        if k < steps:
            sim.step()
    rec["numerical"] = int(sim.numerical.numpy()[0])
    rec["outlines"] = outlines
    return rec


def write_demo(out_dir, steps: int = 900, progress: bool = True) -> dict:
    from .viz.render import draw_scene, save_figure
    import matplotlib.pyplot as plt

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    scene = doorway_scene()
    rec = run_squeeze(scene, steps=steps, progress=progress)
    centers = np.array(rec["center"])
    gap = 0.5
    passed = bool(centers[-1, 0] > 2.2 + scene.robot.rest_radius)
    near = np.abs(centers[:, 0] - 2.2) < 0.1
    summary = {
        "scene": scene.name, "gap_m": gap, "rest_diameter_m": 2 * scene.robot.rest_radius,
        "steps": steps, "dt": scene.robot.dt, "passed_gap": passed,
        "min_scale": float(np.min(rec["scale"])),
        "scale_in_gap": float(np.min(np.array(rec["scale"])[near])) if near.any() else None,
        "min_clearance": float(np.min(rec["clearance"])),
        "final_distance_to_goal": float(np.linalg.norm(centers[-1] - scene.goal)),
        "numerical_failures": rec["numerical"],
    }

    fig, ax = plt.subplots(figsize=(9, 5))
    draw_scene(ax, scene, ring_start=False)
    idx = np.linspace(0, len(rec["outlines"]) - 1, 16).astype(int)
    cmap = plt.get_cmap("viridis")
    for n, i in enumerate(idx):
        pts = np.vstack([rec["outlines"][i], rec["outlines"][i][:1]])
        ax.plot(pts[:, 0], pts[:, 1], color=cmap(n / max(1, len(idx) - 1)), lw=1.2)
    ax.plot(centers[:, 0], centers[:, 1], "--", color="tab:blue", lw=0.8, label="centre")
    ax.set_title(f"Ring squeezing through a {gap:.2f} m gap (rest diameter {2 * scene.robot.rest_radius:.2f} m)")
    ax.legend(loc="upper right", fontsize=8)
    save_figure(fig, out / "rollout.png")

    fig, axes = plt.subplots(3, 1, figsize=(8, 7), sharex=True)
    t = np.array(rec["t"])
    axes[0].plot(t, rec["scale"], color="tab:purple")
    axes[0].axhline(scene.robot.s_min, color="0.5", ls=":", lw=1, label="s_min")
    axes[0].set_ylabel("scale s")
    axes[0].legend(fontsize=8)
    axes[1].plot(t, rec["clearance"], color="tab:orange")
    axes[1].axhline(0, color="k", lw=0.8)
    axes[1].set_ylabel("min clearance [m]")
    axes[2].plot(t, rec["hamiltonian"], label="H")
    axes[2].plot(t, rec["barrier"], label="U_barrier")
    axes[2].plot(t, rec["bulk"], label="U_bulk")
    axes[2].set_ylabel("energy")
    axes[2].set_xlabel("time [s]")
    axes[2].legend(fontsize=8)
    fig.suptitle("Scale and clearance over time")
    save_figure(fig, out / "trace.png")

    jsonio.write(out / "demo.json", summary, indent=1)
    return summary
