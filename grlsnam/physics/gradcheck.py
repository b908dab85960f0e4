"""Gradients proven right: Warp tape gradients against central finite differences.

Each check perturbs every element of its inputs by +-eps, re-runs the forward launches
without a tape, and compares the tape gradient g_tape with the finite-difference g_fd by
rel = ||g_tape - g_fd||_2 / max(||g_fd||_2, 1e-12), all of the check's inputs in one vector.
The differences are always those of the float64 build (eps = 1e-6); a float32 check compares
the float32 build's tape gradient, at the same point, with them (float32 differences would
measure their own rounding, not the adjoint). Tolerances: :data:`TOLERANCES`, per scalar type,
one for the energies and forces and one for the rollout. (``warp.autograd.gradcheck`` compares
element-wise and assumes each launch overwrites its outputs; our kernels accumulate with atomics
into per-step scratch that must be zeroed between evaluations, so the harness below drives the
FD itself.) docs/gradients.md explains the table and its columns.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Callable

import numpy as np
import warp as wp

from warp_kernels import types as wt
from warp_kernels.ipc_barrier import ipc_barrier_kernel

from .. import physics as ph
from ..errors import GrlsnamInputError

EPS = 1e-6
# the largest relative error that passes, per scalar type of the tape checked ("energy": every
# energy, force and Jacobian check; "rollout": the T-step rollout loss)
TOLERANCES = {"float64": {"energy": 1e-6, "rollout": 1e-5},
              "float32": {"energy": 1e-5, "rollout": 1e-4}}
CHECK_GOALS = np.array([[2.0, 0.4], [0.2, -0.1]])  # robot 0 on the Huber tail, robot 1 in the quadratic core
DEFAULT_STEPS = 6
MAX_STEPS = 500   # the T-step check runs 2 x 196 rollouts of T steps: about 0.045 s per step on a 2-core CPU
DTYPE_CHOICES = {"float64": ("float64",), "float32": ("float32",), "both": ("float64", "float32")}


@dataclass
class CheckResult:
    name: str
    rel_error: float
    tolerance: float
    n_inputs: int
    grad_norm: float
    dtype: str = "float64"

    @property
    def passed(self) -> bool:
        # a zero gradient would pass any comparison and prove nothing
        return bool(np.isfinite(self.rel_error) and self.rel_error <= self.tolerance and self.grad_norm > 0)

    def as_dict(self):
        d = asdict(self)
        d["passed"] = self.passed
        return d


@dataclass
class Problem:
    """One check at one scalar type: the arrays differentiated, their tape gradient (computed
    by ``tape_gradient()``) and the scalar ``evaluate()`` whose differences are taken."""

    inputs: list
    tape_gradient: Callable[[], list]
    evaluate: Callable[[], float]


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
            tolerance: float, eps: float = EPS, dtype: str = "float64") -> CheckResult:
    """Relative error between given AD gradients and central differences of ``evaluate``."""
    fd = _finite_difference(arrays, evaluate, eps)
    ad_flat = np.concatenate([np.asarray(a, dtype=np.float64).reshape(-1) for a in ad])
    fd_flat = np.concatenate(fd)
    denom = max(float(np.linalg.norm(fd_flat)), 1e-12)
    rel = float(np.linalg.norm(ad_flat - fd_flat)) / denom
    return CheckResult(name, rel, tolerance, int(fd_flat.size), float(np.linalg.norm(fd_flat)), dtype)


def _dtype_name(dtype) -> str:
    """"float64" / "float32" of a Warp scalar type or of its name (ph.DTYPES read backwards)."""
    return {v: k for k, v in ph.DTYPES.items()}[ph.DTYPES.get(dtype, dtype)]


def _check_steps(steps):
    if isinstance(steps, bool) or not isinstance(steps, (int, np.integer)) or not 1 <= steps <= MAX_STEPS:
        raise GrlsnamInputError("steps", steps, f"must be an integer in [1, {MAX_STEPS}]")


def run_check(name: str, build: Callable[[object], Problem], dtype, kind: str) -> CheckResult:
    """The tape gradient of ``build(dtype)`` against the float64 build's central differences."""
    dname = _dtype_name(dtype)
    tolerance = TOLERANCES[dname][kind]
    checked = build(ph.DTYPES[dname])
    ad = [np.asarray(a, dtype=np.float64) for a in checked.tape_gradient()]
    reference = checked if dname == "float64" else build(wp.float64)
    return compare(name, reference.inputs, ad, reference.evaluate, tolerance, EPS, dname)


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
BARRIER_D = np.concatenate([np.linspace(-0.3, 0.0049, 7), np.linspace(0.0051, 0.499, 23), [0.6, 0.8]])


def _barrier_derivative(d: np.ndarray, dtype) -> np.ndarray:
    """b'(d) from the kernel of one scalar type (default d_hat and d_c)."""
    p = ph.RingParams()
    flat = wp.array(d, dtype=dtype)
    e, g = wp.zeros_like(flat), wp.zeros_like(flat)
    wp.launch(ipc_barrier_kernel, dim=d.size, inputs=[flat, dtype(p.dhat), dtype(p.barrier_dc * p.dhat)], outputs=[e, g])
    return g.numpy().astype(np.float64)


def check_barrier(dtype=wp.float64) -> CheckResult:
    """b'(d) from the kernel against central differences of the float64 b(d), including the
    continuation."""
    dname = _dtype_name(dtype)
    d = BARRIER_D
    eps = 1e-7
    bp, _ = ph.ipc_barrier(d + eps)
    bm, _ = ph.ipc_barrier(d - eps)
    db = _barrier_derivative(d, ph.DTYPES[dname])
    fd = (bp - bm) / (2 * eps)
    rel = float(np.linalg.norm(db - fd) / max(np.linalg.norm(fd), 1e-12))
    return CheckResult("ipc_barrier b'(d)", rel, TOLERANCES[dname]["energy"], d.size, float(np.linalg.norm(fd)), dname)


ENERGY_TERMS = ("goal", "barrier", "bulk", "smooth", "stretch", "target", "kinetic", "potential")


def _energy_problem(term: str, with_raster: bool, goal_per_sample: bool):
    def build(dtype) -> Problem:
        model = ph.RingModel(ph.RingParams(), dtype, goal_per_sample=goal_per_sample)
        world = check_scene(model, with_raster)
        batch = world.batch
        st = check_state(model, batch, momenta=True)
        ctrl = ph.RingControls.constant(model, batch, world.n_max, goal=CHECK_GOALS)
        col = wt.ENERGY_FIELDS.index(term)
        scratch = ph.StepScratch.zeros(model, batch, requires_grad=True)
        out = wp.zeros((batch, wt.N_ENERGY), dtype=model.dtype, requires_grad=True)

        def evaluate() -> float:
            scratch.zero()
            ph.launch_energy(model, world, st, ctrl, scratch, out)
            return float(out.numpy()[:, col].astype(np.float64).sum())

        def tape_gradient():
            tape = wp.Tape()
            scratch.zero()
            with tape:
                ph.launch_energy(model, world, st, ctrl, scratch, out)
            seed = np.zeros((batch, wt.N_ENERGY))
            seed[:, col] = 1.0
            tape.backward(grads={out: wp.array(seed, dtype=model.dtype)})
            ad = [a.grad.numpy().copy() for a in st.arrays]
            tape.zero()
            return ad

        return Problem(st.arrays, tape_gradient, evaluate)
    return build


def check_energy_term(term: str, with_raster: bool = False, dtype=wp.float64, goal_per_sample: bool = False) -> CheckResult:
    """Tape gradient of one energy column against finite differences, w.r.t. q (and p)."""
    label = f"energy {term}" + (" (raster)" if with_raster else "") + (" (goal per sample)" if goal_per_sample else "")
    return run_check(label, _energy_problem(term, with_raster, goal_per_sample), dtype, "energy")


def _forces_problem(with_raster: bool, goal_per_sample: bool):
    def build(dtype) -> Problem:
        model = ph.RingModel(ph.RingParams(), dtype, goal_per_sample=goal_per_sample)
        world = check_scene(model, with_raster)
        st = check_state(model, world.batch)
        ctrl = ph.RingControls.constant(model, world.batch, world.n_max, goal=CHECK_GOALS)
        scratch = ph.StepScratch.zeros(model, world.batch)
        out = wp.zeros((world.batch, wt.N_ENERGY), dtype=model.dtype)

        def tape_gradient():   # not a tape: the hand-written forces, which must be -dR/dq
            scratch.zero()
            ph.launch_forces(model, world, st, ctrl, scratch)
            return [-f.numpy().copy() for f in scratch.forces]

        def evaluate() -> float:
            scratch.zero()
            ph.launch_energy(model, world, st, ctrl, scratch, out)
            return float(out.numpy()[:, wt.POTENTIAL].astype(np.float64).sum())

        return Problem([st.center, st.theta, st.scale, st.psi], tape_gradient, evaluate)
    return build


def check_forces_are_minus_gradient(with_raster: bool = False, goal_per_sample: bool = False,
                                    dtype=wp.float64) -> CheckResult:
    """Hand-written generalized forces (zero momenta) against -dR/dq by finite differences."""
    label = "forces = -dR/dq" + (" (raster)" if with_raster else "") + (" (goal per sample)" if goal_per_sample else "")
    return run_check(label, _forces_problem(with_raster, goal_per_sample), dtype, "energy")


def _jacobian_problem(with_raster: bool):
    def build(dtype) -> Problem:
        model = ph.RingModel(ph.RingParams(), dtype)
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
            return float(sum(np.sum(p * f.numpy().astype(np.float64)) for p, f in zip(proj, scratch.forces)))

        def tape_gradient():
            tape = wp.Tape()
            scratch.zero()
            with tape:
                ph.launch_forces(model, world, st, ctrl, scratch)
            tape.backward(grads={f: wp.array(p, dtype=f.dtype) for f, p in zip(scratch.forces, proj)})
            return [a.grad.numpy().copy() for a in inputs]

        return Problem(inputs, tape_gradient, evaluate)
    return build


def check_force_jacobian(with_raster: bool = False, dtype=wp.float64) -> CheckResult:
    """Tape gradient of a random projection <c, F(q, p)> (friction included) against FD."""
    label = "force Jacobian (with friction)" + (" (raster)" if with_raster else "")
    return run_check(label, _jacobian_problem(with_raster), dtype, "energy")


def _rollout_problem(horizon: int):
    def build(dtype) -> Problem:
        model = ph.RingModel(ph.RingParams(), dtype)
        world = check_scene(model, with_raster=False)
        batch = world.batch
        ctrl = ph.RingControls.constant(model, batch, world.n_max, goal=CHECK_GOALS, port=(0.3, -0.2),
                                        requires_grad=True)
        roll = ph.RingRollout(model, world, ctrl, horizon, requires_grad=True)
        roll.initial.copy_from(check_state(model, batch, momenta=True))
        ref = wp.array(np.tile([0.3, 0.1], (batch, 1)), dtype=model.vec)
        loss = wp.zeros(1, dtype=model.dtype, requires_grad=True)
        inputs = roll.initial.arrays + [ctrl.beta, ctrl.lam, ctrl.alpha, ctrl.mu, ctrl.port, ctrl.goal]
        tape = roll.tape

        def evaluate() -> float:
            roll.tape = None
            roll.run_with_tracking_loss(ref, loss)
            return float(loss.numpy()[0])

        def tape_gradient():
            roll.tape = tape
            roll.run_with_tracking_loss(ref, loss)
            roll.tape.backward(loss=loss)
            return [a.grad.numpy().copy() for a in inputs]

        return Problem(inputs, tape_gradient, evaluate)
    return build


def check_rollout(horizon: int = DEFAULT_STEPS, dtype=wp.float64) -> CheckResult:
    """d loss / d (initial state, beta, lambda, alpha, mu, port, goal) of a T-step rollout."""
    _check_steps(horizon)
    return run_check(f"rollout loss, T={horizon}", _rollout_problem(int(horizon)), dtype, "rollout")


def run_all(dtypes=("float64",), steps: int = DEFAULT_STEPS) -> list[CheckResult]:
    """Every check, for each scalar type in ``dtypes`` ("float64", "float32"), the rollout of
    ``steps`` steps."""
    for d in dtypes:
        if d not in ph.DTYPES:
            raise GrlsnamInputError("dtype", d, f"must be one of {sorted(ph.DTYPES)}")
    _check_steps(steps)
    results = []
    for name in dtypes:
        dtype = ph.DTYPES[name]
        results.append(check_barrier(dtype))
        for term in ENERGY_TERMS:
            results.append(check_energy_term(term, dtype=dtype))
        results.append(check_energy_term("barrier", with_raster=True, dtype=dtype))
        results.append(check_forces_are_minus_gradient(dtype=dtype))
        results.append(check_forces_are_minus_gradient(with_raster=True, dtype=dtype))
        results.append(check_energy_term("goal", goal_per_sample=True, dtype=dtype))
        results.append(check_forces_are_minus_gradient(goal_per_sample=True, dtype=dtype))
        results.append(check_force_jacobian(dtype=dtype))
        results.append(check_rollout(steps, dtype=dtype))
    return results


LEGEND = (
    "rel. error = ||g_tape - g_fd||_2 / ||g_fd||_2, one vector of all of a check's inputs; g_fd: central\n"
    "             differences (eps = 1e-6) of the float64 build, g_tape: the gradient of the dtype's build\n"
    "             (for 'forces = -dR/dq': minus its hand-written forces)\n"
    "inputs     = the number of scalar input values perturbed (every element of the arrays the check\n"
    "             differentiates with respect to: q, p, controls)\n"
    "grad_norm  = ||g_fd||_2, the size of the gradient checked (a check with grad_norm 0 fails: it proves nothing)\n"
    "tolerance  = the largest rel. error that passes, per dtype (docs/gradients.md); result: ok or FAIL")


def format_table(results: list[CheckResult]) -> str:
    lines = [f"{'check':40s} {'dtype':>7s} {'rel. error':>11s} {'tolerance':>10s} {'inputs':>7s} "
             f"{'grad_norm':>10s}  result"]
    for r in results:
        lines.append(f"{r.name:40s} {r.dtype:>7s} {r.rel_error:11.2e} {r.tolerance:10.0e} {r.n_inputs:7d} "
                     f"{r.grad_norm:10.3g}  {'ok' if r.passed else 'FAIL'}")
    return "\n".join(lines)


def format_summary(results: list[CheckResult]) -> str:
    """One line: how many checks passed and, per scalar type, the worst relative error."""
    passed = sum(r.passed for r in results)
    worst = []
    for dname in dict.fromkeys(r.dtype for r in results):
        rows = [r for r in results if r.dtype == dname]
        w = max(rows, key=lambda r: r.rel_error if np.isfinite(r.rel_error) else np.inf)
        worst.append(f"{w.rel_error:.2e} in {dname} ({w.name}, tolerance {w.tolerance:.0e})")
    line = f"{passed} of {len(results)} checks passed; worst rel. error " + ", ".join(worst)
    failed = [f"{r.name} [{r.dtype}]" for r in results if not r.passed]
    if failed:
        line += "; FAILED: " + ", ".join(failed)
    return line
