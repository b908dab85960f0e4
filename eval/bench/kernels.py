"""Kernel benchmark: one batched ring step and a 6-step forward+backward, Warp against torch.

    python -m eval.bench.kernels [--batches 1 16 64 256 1024] [--out results/bench/kernels.json]
    grlsnam bench kernels ...

For each batch size B (K = 64 samples, N = 16 circles per robot, float32) it times
* ``step``: one symplectic Euler step (Warp: 3 launches; torch: eager, forces by autograd),
* ``rollout``: a 6-step rollout plus a tracking loss, forward and backward (Warp: ``wp.Tape``;
  torch: ``create_graph=True`` and ``loss.backward()``), and the same Warp rollout replayed
  from a CPU graph captured with ``wp.ScopedCapture``.
``recorded`` is the same step through :class:`grlsnam.physics.RingSimulator` (launches
recorded once with ``record_cmd``), and for the rollout the same tape replayed through
:class:`grlsnam.physics.recorded_tape.RecordedTape` (forward and adjoint launches recorded once; the
benchmark checks that it gives the tape's gradient bit for bit). Times are the best of repeated runs (seconds). Ratios: torch / Warp (>1 means Warp is faster)
and backward / forward. All functions of one batch size take turns within every repetition
(:func:`interleaved_best`), so a drift in the machine's speed hits Warp and torch alike.
"""

from __future__ import annotations

import argparse
import os
import time
from pathlib import Path

import numpy as np
import torch
import warp as wp

from grlsnam import jsonio
from grlsnam import physics as ph

from .torch_ring import TorchRing, torch_obstacles

HORIZON = 6


def interleaved_best(fns: dict, repeats: int, block: int = 3) -> dict:
    """Best time of each function over ``repeats`` rounds, the functions taking turns within
    every round (``block`` calls each, the first one a warm-up that is not timed: torch's
    worker threads keep spinning for a while after a call and slow whatever runs next). On a
    shared machine whose speed drifts, Warp and torch then see the same conditions, and the
    minimum is the least noisy estimate of each."""
    best = {k: np.inf for k in fns}
    for _ in range(repeats):
        for k, fn in fns.items():
            fn()
            for _ in range(block - 1):
                t0 = time.perf_counter()
                fn()
                best[k] = min(best[k], time.perf_counter() - t0)
    return {k: float(v) for k, v in best.items()}


def bench_world(model: ph.RingModel, batch: int, n_obs: int, seed: int = 0):
    """N circles around each robot, their surfaces 0.25-1.1 m outside the resting ring at the
    origin (the rings start within ~0.15 m of it): most pairs within the barrier's d_hat and the
    soft clearance's cap, none penetrating at the start (a rollout from inside an obstacle times
    the barrier's continuation and blows up)."""
    rng = np.random.default_rng(seed)
    extent = model.params.rest_radius * model.params.shrink
    circles = []
    for _ in range(batch):
        ang = rng.uniform(0, 2 * np.pi, n_obs)
        r = rng.uniform(0.1, 0.3, n_obs)
        dist = extent + r + rng.uniform(0.25, 1.1, n_obs)
        circles.append(np.column_stack([dist * np.cos(ang), dist * np.sin(ang), r]))
    return ph.RingWorld.build(model, circles)


def bench_batch(batch: int, n_obs: int = 16, repeats: int = 5, capture: bool = True) -> dict:
    model = ph.RingModel(ph.RingParams(n_samples=64), wp.float32)
    world = bench_world(model, batch, n_obs)
    rng = np.random.default_rng(1)
    init = dict(center=rng.normal(0, 0.05, (batch, 2)), theta=rng.uniform(-0.3, 0.3, batch),
                scale=np.ones(batch), p_center=rng.normal(0, 0.2, (batch, 2)))
    ctrl = ph.RingControls.constant(model, batch, world.n_max, goal=(2.0, 0.5), requires_grad=True)

    # --- Warp: one step
    state = ph.RingState.zeros(model, batch).assign(**init)
    out = ph.RingState.zeros(model, batch)
    scratch = ph.StepScratch.zeros(model, batch)
    numerical = wp.zeros(batch, dtype=wp.int32)

    def warp_step():
        scratch.zero()
        ph.launch_step(model, world, state, ctrl, scratch, out, numerical)
        wp.synchronize()

    sim = ph.RingSimulator(model, world, ctrl)
    sim.state.assign(**init)

    # --- Warp: 6-step forward + backward
    roll = ph.RingRollout(model, world, ctrl, HORIZON, requires_grad=True)
    roll.initial.assign(**init)
    ref = wp.zeros(batch, dtype=model.vec)
    loss = wp.zeros(1, dtype=model.dtype, requires_grad=True)

    def warp_forward():
        roll.run_with_tracking_loss(ref, loss)

    def warp_backward():
        roll.tape.zero()
        roll.tape.backward(loss=loss)
        wp.synchronize()

    def warp_fwd_bwd():
        warp_forward()
        warp_backward()

    warp_fwd_bwd()
    grad_check = roll.initial.center.grad.numpy().copy()
    if not (np.all(np.isfinite(grad_check)) and np.isfinite(loss.numpy()[0])):
        raise RuntimeError(f"B={batch}: the benchmark rollout is not finite (loss {loss.numpy()[0]})")

    # the same taped rollout replayed from launches recorded once (forward and adjoint)
    rec = roll.recorded(zero_first=[loss])

    def warp_recorded_fwd_bwd():
        rec.forward()
        rec.zero()
        rec.backward(loss)
        wp.synchronize()

    warp_recorded_fwd_bwd()
    if not np.array_equal(roll.initial.center.grad.numpy(), grad_check):
        raise RuntimeError("recorded tape replay changed the gradient")

    graph = None
    if capture:
        try:
            with wp.ScopedCapture() as cap:
                warp_fwd_bwd()
            graph = cap.graph
            wp.capture_launch(graph)
            wp.synchronize()
            if not np.allclose(roll.initial.center.grad.numpy(), grad_check, rtol=1e-4, atol=1e-6):
                graph = None  # a replay that changes the answer does not count
        except Exception as exc:  # noqa: BLE001 - report, don't fail the benchmark
            print(f"  (ScopedCapture unavailable: {exc})")
            graph = None

    # --- torch
    tr = TorchRing(model, dtype=torch.float32)
    obs = torch_obstacles(world).to(torch.float32)
    alpha = torch.tensor(ctrl.alpha.numpy())
    goal = torch.tensor(ctrl.goal.numpy())
    beta = torch.tensor(ctrl.beta.numpy())
    lam = torch.tensor(ctrl.lam.numpy())
    mu = torch.tensor(ctrl.mu.numpy())
    port = torch.tensor(ctrl.port.numpy())
    n = model.params.n_ctrl

    def torch_state(requires_grad):
        st = {k: torch.zeros(batch, 2) for k in ("center", "p_center")}
        st.update(theta=torch.zeros(batch), scale=torch.ones(batch), psi=torch.zeros(batch, n, 2),
                  p_theta=torch.zeros(batch), p_scale=torch.zeros(batch), p_psi=torch.zeros(batch, n, 2))
        for k, v in init.items():
            st[k] = torch.tensor(v, dtype=torch.float32)
        if requires_grad:
            for v in st.values():
                v.requires_grad_()
        return st

    def torch_step():
        tr.step(torch_state(False), obs, alpha, goal, beta, lam, mu, port, create_graph=False)

    def torch_fwd_bwd():
        st0 = torch_state(True)
        st = st0
        total = 0.0
        for _ in range(HORIZON):
            st = tr.step(st, obs, alpha, goal, beta, lam, mu, port, create_graph=True)
            total = total + ((st["center"]) ** 2).sum() + (st["theta"] ** 2).sum() + ((st["scale"] - 1) ** 2).sum() \
                + (st["p_center"] ** 2).sum() + (st["psi"] ** 2).sum()
        total.backward()

    def torch_fwd():
        st = torch_state(True)
        for _ in range(HORIZON):
            st = tr.step(st, obs, alpha, goal, beta, lam, mu, port, create_graph=True)

    fns = {"warp_step": warp_step, "warp_recorded": lambda: (sim.step(), wp.synchronize()),
           "torch_step": torch_step,
           "warp_fwd": lambda: (warp_forward(), wp.synchronize()), "warp_fb": warp_fwd_bwd,
           "warp_rec_fb": warp_recorded_fwd_bwd,
           "torch_fwd": torch_fwd, "torch_fb": torch_fwd_bwd}
    if graph is not None:
        fns["warp_captured"] = lambda: (wp.capture_launch(graph), wp.synchronize())
    best = interleaved_best(fns, repeats)
    t_warp_step, t_warp_step_recorded, t_torch_step = best["warp_step"], best["warp_recorded"], best["torch_step"]
    t_warp_fwd, t_warp_fb, t_torch_fwd, t_torch_fb = best["warp_fwd"], best["warp_fb"], best["torch_fwd"], best["torch_fb"]
    t_capture = best.get("warp_captured")
    return {
        "batch": batch, "samples": model.params.n_samples, "obstacles": n_obs,
        "warp_step_s": t_warp_step, "warp_step_recorded_s": t_warp_step_recorded, "torch_step_s": t_torch_step,
        "step_speedup_torch_over_warp": t_torch_step / t_warp_step,
        "recorded_step_speedup_torch_over_warp": t_torch_step / t_warp_step_recorded,
        "warp_rollout_fwd_s": t_warp_fwd, "warp_rollout_fwd_bwd_s": t_warp_fb,
        "warp_backward_over_forward": (t_warp_fb - t_warp_fwd) / t_warp_fwd,
        "warp_rollout_captured_fwd_bwd_s": t_capture,
        "warp_rollout_recorded_fwd_bwd_s": best["warp_rec_fb"],
        "recorded_rollout_speedup_torch_over_warp": t_torch_fb / best["warp_rec_fb"],
        "torch_rollout_fwd_s": t_torch_fwd, "torch_rollout_fwd_bwd_s": t_torch_fb,
        "torch_backward_over_forward": (t_torch_fb - t_torch_fwd) / t_torch_fwd,
        "rollout_speedup_torch_over_warp": t_torch_fb / t_warp_fb,
    }


def format_rows(rows) -> str:
    head = (f"{'B':>5s} {'warp step':>10s} {'recorded':>10s} {'torch step':>10s} {'x':>6s} | {'warp 6fb':>9s} {'recorded':>9s} "
            f"{'captured':>9s} {'torch 6fb':>9s} {'x':>6s} {'x rec':>6s} | {'bwd/fwd warp':>12s} {'torch':>6s}")
    lines = [head]
    for r in rows:
        cap = r["warp_rollout_captured_fwd_bwd_s"]
        lines.append(
            f"{r['batch']:5d} {r['warp_step_s'] * 1e3:8.3f}ms {r['warp_step_recorded_s'] * 1e3:8.3f}ms "
            f"{r['torch_step_s'] * 1e3:8.3f}ms {r['step_speedup_torch_over_warp']:6.1f} | {r['warp_rollout_fwd_bwd_s'] * 1e3:7.2f}ms "
            f"{r['warp_rollout_recorded_fwd_bwd_s'] * 1e3:7.2f}ms "
            f"{(cap * 1e3 if cap else float('nan')):7.2f}ms {r['torch_rollout_fwd_bwd_s'] * 1e3:7.2f}ms "
            f"{r['rollout_speedup_torch_over_warp']:6.1f} {r['recorded_rollout_speedup_torch_over_warp']:6.1f} | "
            f"{r['warp_backward_over_forward']:12.2f} "
            f"{r['torch_backward_over_forward']:6.2f}")
    return "\n".join(lines)


def run(batches=(1, 16, 64, 256, 1024), out: str | None = "results/bench/kernels.json", repeats: int = 5) -> list:
    rows = []
    for b in batches:
        rows.append(bench_batch(b, repeats=repeats))
        print(format_rows(rows[-1:]).splitlines()[-1], flush=True)
    if out:
        path = Path(out)
        path.parent.mkdir(parents=True, exist_ok=True)
        meta = {"warp": wp.__version__, "torch": torch.__version__, "torch_threads": torch.get_num_threads(),
                "cpu_count": os.cpu_count(), "dtype": "float32", "horizon": HORIZON,
                "timing": f"interleaved best of {repeats}"}
        jsonio.write(path, {"meta": meta, "rows": rows}, indent=1)
    return rows


def main(argv=None):
    from grlsnam.invocation import doc_summary
    ap = argparse.ArgumentParser(description=doc_summary(__doc__))
    ap.add_argument("--batches", type=int, nargs="+", default=[1, 16, 64, 256, 1024])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--out", default="results/bench/kernels.json")
    args = ap.parse_args(argv)
    print(format_rows([]))
    run(args.batches, args.out, args.repeats)


if __name__ == "__main__":
    main()
