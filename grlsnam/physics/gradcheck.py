"""Gradients proven right: Warp tape gradients against central finite differences in float64.

Each check perturbs every element of its inputs by +-eps, re-runs the forward launches
without a tape, and compares the tape gradient g_ad with the finite-difference g_fd by
rel = ||g_ad - g_fd||_2 / max(||g_fd||_2, 1e-12). Thresholds: 1e-6 for energies and forces,
1e-5 for the 6-step rollout. (``warp.autograd.gradcheck`` compares element-wise and assumes
each launch overwrites its outputs; our kernels accumulate with atomics into per-step
scratch that must be zeroed between evaluations, so the harness below drives the FD itself.)
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Callable

import numpy as np
import warp as wp

from warp_kernels import types as wt

from .. import physics as ph

ENERGY_TOL = 1e-6
CHECK_GOALS = np.array([[2.0, 0.4], [0.2, -0.1]])  # robot 0 on the Huber tail, robot 1 in the quadratic core
ROLLOUT_TOL = 1e-5


@dataclass
class CheckResult:
    name: str
    rel_error: float
    tolerance: float
    n_inputs: int
    grad_norm: float

    @property
    def passed(self) -> bool:
        return bool(np.isfinite(self.rel_error) and self.rel_error <= self.tolerance)

    def as_dict(self):
        d = asdict(self)
        d["passed"] = self.passed
        return d


def _finite_difference(arrays: list[wp.array], evaluate: Callable[[], float], eps: float) -> list[np.ndarray]:
    grads = []
    for arr in arrays:
        base = arr.numpy().copy()
        flat = base.reshape(-1)
        g = np.zeros_like(flat)
        for i in range(flat.size):
            orig = flat[i]
            flat[i] = orig + eps
            arr.assign(base)
            up = evaluate()
            flat[i] = orig - eps
            arr.assign(base)
            down = evaluate()
            flat[i] = orig
            g[i] = (up - down) / (2.0 * eps)
        arr.assign(base)
        grads.append(g)
    return grads


def compare(name: str, arrays: list[wp.array], ad: list[np.ndarray], evaluate: Callable[[], float],
            tolerance: float, eps: float = 1e-6) -> CheckResult:
    """Relative error between given AD gradients and central differences of ``evaluate``."""
    fd = _finite_difference(arrays, evaluate, eps)
    ad_flat = np.concatenate([np.asarray(a, dtype=np.float64).reshape(-1) for a in ad])
    fd_flat = np.concatenate(fd)
    denom = max(float(np.linalg.norm(fd_flat)), 1e-12)
    rel = float(np.linalg.norm(ad_flat - fd_flat)) / denom
    return CheckResult(name, rel, tolerance, int(fd_flat.size), float(np.linalg.norm(fd_flat)))


# ----------------------------------------------------------------------------- fixtures
def check_scene(model: ph.RingModel, with_raster: bool):
    """A small two-robot world: robot 0 among circles, robot 1 beside circles and a raster wall."""
    circles = [np.array([[0.62, 0.1, 0.3], [-0.3, 0.6, 0.2], [3.0, 3.0, 0.5]]), np.array([[0.0, -0.72, 0.35]])]
    rasters, ids = None, None
    if with_raster:
        res = 0.05
        xs = (np.arange(40) + 0.5) * res - 1.0
        ys = (np.arange(40) + 0.5) * res - 1.0
        sdf = 0.55 - xs[None, :] + 0.1 * np.sin(3 * ys)[:, None]  # a wavy wall at x ~ 0.55
        rasters, ids = [(sdf, (-1.0, -1.0), res)], [-1, 0]
    return ph.RingWorld.build(model, circles, rasters, ids)


def check_state(model: ph.RingModel, batch: int, seed: int = 0, momenta: bool = False) -> ph.RingState:
    rng = np.random.default_rng(seed)
    st = ph.RingState.zeros(model, batch, requires_grad=True)
    st.assign(center=rng.normal(0, 0.03, (batch, 2)), theta=rng.uniform(-0.4, 0.4, batch),
              scale=rng.uniform(0.85, 1.1, batch), psi=rng.normal(0, 0.015, (batch, model.params.n_ctrl, 2)))
    if momenta:
        st.assign(p_center=rng.normal(0, 0.3, (batch, 2)), p_theta=rng.normal(0, 0.2, batch),
                  p_scale=rng.normal(0, 0.1, batch), p_psi=rng.normal(0, 0.05, (batch, model.params.n_ctrl, 2)))
    return st


# ----------------------------------------------------------------------------- checks
def check_barrier() -> CheckResult:
    """b'(d) from the kernel against central differences of b(d), including the continuation."""
    d = np.concatenate([np.linspace(-0.3, 0.0049, 7), np.linspace(0.0051, 0.499, 23), [0.6, 0.8]])
    eps = 1e-7
    bp, _ = ph.ipc_barrier(d + eps)
    bm, _ = ph.ipc_barrier(d - eps)
    _, db = ph.ipc_barrier(d)
    fd = (bp - bm) / (2 * eps)
    rel = float(np.linalg.norm(db - fd) / max(np.linalg.norm(fd), 1e-12))
    return CheckResult("ipc_barrier b'(d)", rel, ENERGY_TOL, d.size, float(np.linalg.norm(fd)))


ENERGY_TERMS = ("goal", "barrier", "bulk", "smooth", "stretch", "target", "kinetic", "potential")


def check_energy_term(term: str, with_raster: bool = False, dtype=wp.float64, goal_per_sample: bool = False) -> CheckResult:
    """Tape gradient of one energy column against finite differences, w.r.t. q (and p)."""
    model = ph.RingModel(ph.RingParams(), dtype, goal_per_sample=goal_per_sample)
    world = check_scene(model, with_raster)
    batch = world.batch
    st = check_state(model, batch, momenta=True)
    ctrl = ph.RingControls.constant(model, batch, world.n_max, goal=CHECK_GOALS)
    col = wt.ENERGY_FIELDS.index(term)
    scratch = ph.StepScratch.zeros(model, batch, requires_grad=True)
    out = wp.zeros((batch, wt.N_ENERGY), dtype=model.dtype, requires_grad=True)
    inputs = st.arrays

    def evaluate() -> float:
        scratch.zero()
        ph.launch_energy(model, world, st, ctrl, scratch, out)
        return float(out.numpy()[:, col].sum())

    tape = wp.Tape()
    scratch.zero()
    with tape:
        ph.launch_energy(model, world, st, ctrl, scratch, out)
    seed = np.zeros((batch, wt.N_ENERGY))
    seed[:, col] = 1.0
    tape.backward(grads={out: wp.array(seed, dtype=model.dtype)})
    ad = [a.grad.numpy().copy() for a in inputs]
    tape.zero()
    label = f"energy {term}" + (" (raster)" if with_raster else "") + (" (goal per sample)" if goal_per_sample else "")
    return compare(label, inputs, ad, evaluate, ENERGY_TOL)


def check_forces_are_minus_gradient(with_raster: bool = False, goal_per_sample: bool = False) -> CheckResult:
    """Hand-written generalized forces (zero momenta) against -dR/dq by finite differences."""
    model = ph.RingModel(ph.RingParams(), wp.float64, goal_per_sample=goal_per_sample)
    world = check_scene(model, with_raster)
    st = check_state(model, world.batch)
    ctrl = ph.RingControls.constant(model, world.batch, world.n_max, goal=CHECK_GOALS)
    scratch = ph.StepScratch.zeros(model, world.batch)
    ph.launch_forces(model, world, st, ctrl, scratch)
    ad = [-f.numpy().copy() for f in scratch.forces]
    col = wt.POTENTIAL
    out = wp.zeros((world.batch, wt.N_ENERGY), dtype=model.dtype)

    def evaluate() -> float:
        scratch.zero()
        ph.launch_energy(model, world, st, ctrl, scratch, out)
        return float(out.numpy()[:, col].sum())

    label = "forces = -dR/dq" + (" (raster)" if with_raster else "") + (" (goal per sample)" if goal_per_sample else "")
    return compare(label, [st.center, st.theta, st.scale, st.psi], ad, evaluate, ENERGY_TOL)


def check_force_jacobian(with_raster: bool = False) -> CheckResult:
    """Tape gradient of a random projection <c, F(q, p)> (friction included) against FD."""
    model = ph.RingModel(ph.RingParams(), wp.float64)
    world = check_scene(model, with_raster)
    st = check_state(model, world.batch, momenta=True)
    ctrl = ph.RingControls.constant(model, world.batch, world.n_max, goal=CHECK_GOALS, requires_grad=True)
    scratch = ph.StepScratch.zeros(model, world.batch, requires_grad=True)
    rng = np.random.default_rng(3)
    proj = [rng.normal(size=f.numpy().shape) for f in scratch.forces]
    inputs = st.arrays + [ctrl.beta, ctrl.lam, ctrl.alpha, ctrl.goal]

    def evaluate() -> float:
        scratch.zero()
        ph.launch_forces(model, world, st, ctrl, scratch)
        return float(sum(np.sum(p * f.numpy()) for p, f in zip(proj, scratch.forces)))

    tape = wp.Tape()
    scratch.zero()
    with tape:
        ph.launch_forces(model, world, st, ctrl, scratch)
    tape.backward(grads={f: wp.array(p, dtype=f.dtype) for f, p in zip(scratch.forces, proj)})
    ad = [a.grad.numpy().copy() for a in inputs]
    label = "force Jacobian (with friction)" + (" (raster)" if with_raster else "")
    return compare(label, inputs, ad, evaluate, ENERGY_TOL)


def check_rollout(horizon: int = 6) -> CheckResult:
    """d loss / d (initial state, beta, lambda, alpha, mu, port) of a T-step rollout."""
    model = ph.RingModel(ph.RingParams(), wp.float64)
    world = check_scene(model, with_raster=False)
    batch = world.batch
    ctrl = ph.RingControls.constant(model, batch, world.n_max, goal=CHECK_GOALS, port=(0.3, -0.2), requires_grad=True)
    roll = ph.RingRollout(model, world, ctrl, horizon, requires_grad=True)
    init = check_state(model, batch, momenta=True)
    roll.initial.copy_from(init)
    ref = wp.array(np.tile([0.3, 0.1], (batch, 1)), dtype=model.vec)
    loss = wp.zeros(1, dtype=model.dtype, requires_grad=True)
    inputs = roll.initial.arrays + [ctrl.beta, ctrl.lam, ctrl.alpha, ctrl.mu, ctrl.port]

    def evaluate() -> float:
        roll.tape = None
        roll.run_with_tracking_loss(ref, loss)
        return float(loss.numpy()[0])

    roll.tape = wp.Tape()
    roll.run_with_tracking_loss(ref, loss)
    roll.tape.backward(loss=loss)
    ad = [a.grad.numpy().copy() for a in inputs]
    return compare(f"rollout loss, T={horizon}", inputs, ad, evaluate, ROLLOUT_TOL)


def run_all() -> list[CheckResult]:
    results = [check_barrier()]
    for term in ENERGY_TERMS:
        results.append(check_energy_term(term))
    results.append(check_energy_term("barrier", with_raster=True))
    results.append(check_forces_are_minus_gradient())
    results.append(check_forces_are_minus_gradient(with_raster=True))
    results.append(check_energy_term("goal", goal_per_sample=True))
    results.append(check_forces_are_minus_gradient(goal_per_sample=True))
    results.append(check_force_jacobian())
    results.append(check_rollout())
    return results


def format_table(results: list[CheckResult]) -> str:
    lines = [f"{'check':40s} {'rel. error':>11s} {'tolerance':>10s} {'inputs':>7s}  result"]
    for r in results:
        lines.append(f"{r.name:40s} {r.rel_error:11.2e} {r.tolerance:10.0e} {r.n_inputs:7d}  {'ok' if r.passed else 'FAIL'}")
    return "\n".join(lines)
