"""The ring model (paper Sec. 3, Appendix C.1 eqs. 34-36; constants of Appendix E): one
:class:`RingParams` in one scalar type as the kernels' constants, the B-spline basis tables of
the samples X_j = sum_i B_ji P_i, the rest shape's references and the kernels built for that type.

Model/state/control split (as in Newton): the model is immutable; one time step lives in
:class:`~grlsnam.physics.state.RingState`, the per-robot weights and inputs in
:class:`~grlsnam.physics.controls.RingControls`, each robot's obstacles in
:class:`~grlsnam.physics.world.RingWorld`.
"""

from __future__ import annotations

import functools
import types

import numpy as np
import warp as wp

import warp_kernels  # noqa: F401  (initialises Warp)
from warp_kernels import types as wt
from warp_kernels.bspline import bspline_basis_kernel, ring_geometry_kernel
from warp_kernels.conservative_advance import step_fraction_kernel
from warp_kernels.distance import min_clearance_kernel
from warp_kernels.generalized_force import contact_force_kernel, generalized_force_kernel
from warp_kernels.goal import goal_force_kernel
from warp_kernels.integrator import symplectic_euler_kernel
from warp_kernels.ring_energy import ring_energy_kernel, ring_sums_kernel
from warp_kernels.trajectory_loss import state_tracking_loss_kernel

from ..robot import RingParams

DTYPES = {"float32": wp.float32, "float64": wp.float64}
NP_DTYPES = {wp.float32: np.float32, wp.float64: np.float64}


class RingModel:
    """Immutable constants and basis tables of one :class:`RingParams` in one scalar type."""

    def __init__(self, params: RingParams = RingParams(), dtype=wp.float32, goal_per_sample: bool = False):
        """``goal_per_sample``: the goal attraction on every sample (Algorithm 1 line 9) instead of
        on the centre (docs/physics.md, "Where the goal force acts", compares the two)."""
        self.params = params
        self.goal_per_sample = bool(goal_per_sample)
        self.dtype = DTYPES.get(dtype, dtype)
        self.vec = wt.VEC2[self.dtype]
        self.np_dtype = NP_DTYPES[self.dtype]
        self._zero_impulses = {}   # batch size -> a (B,) zero impulse, read-only for the kernels
        n, k = params.n_ctrl, params.n_samples
        self.weights = wp.zeros((k, 4), dtype=self.dtype)
        self.dweights = wp.zeros((k, 4), dtype=self.dtype)
        self.ddweights = wp.zeros((k, 4), dtype=self.dtype)
        self.first = wp.zeros(k, dtype=wp.int32)
        wp.launch(bspline_basis_kernel, dim=k, inputs=[n, k, self.dtype(1.0)],
                  outputs=[self.weights, self.dweights, self.ddweights, self.first])
        ang = 2.0 * np.pi * np.arange(n) / n
        rest = params.rest_radius * np.stack([np.cos(ang), np.sin(ang)], axis=1)
        self.rest_np = rest
        self.rest = wp.array(rest, dtype=self.vec)
        # rest-shape references from the dense basis (float64 in numpy)
        dense = [self.dense_basis(w) for w in (self.weights, self.dweights, self.ddweights)]
        a, a1, a2 = (m @ rest for m in dense)
        self.l_ref_np = np.linalg.norm(a1, axis=1)
        self.kappa_ref_np = (a1[:, 0] * a2[:, 1] - a1[:, 1] * a2[:, 0]) / self.l_ref_np**3
        self.a_ref = 0.5 * float(np.sum(a[:, 0] * np.roll(a[:, 1], -1) - a[:, 1] * np.roll(a[:, 0], -1)))
        self.l_ref = wp.array(self.l_ref_np, dtype=self.dtype)
        self.kappa_ref = wp.array(self.kappa_ref_np, dtype=self.dtype)
        values = dict(
            dhat=params.dhat, k_bulk=params.k_bulk, area_alpha=params.area_alpha,
            area_beta=params.area_beta, a_ref=self.a_ref, k_smooth=params.k_smooth,
            k_stretch=params.k_stretch, k_target=params.k_target, soft_kappa=params.soft_kappa,
            soft_dclip=params.soft_dclip, soft_dcap=params.soft_dcap,
            mass_center=params.mass_center, inertia=params.inertia, mass_scale=params.mass_scale,
            mass_shape=params.mass_shape, gamma_center=params.gamma_center,
            gamma_theta=params.gamma_theta, gamma_scale=params.gamma_scale,
            gamma_shape=params.gamma_shape, contact_mu=params.contact_mu, dt=params.dt,
            s_min=params.s_min, s_max=params.s_max, barrier_dc=params.barrier_dc,
            goal_huber=params.goal_huber, goal_per_sample=1.0 if goal_per_sample else 0.0,
            safe_step=float(params.safe_step),
        )
        self.model = wt.make_struct(wt.MODEL, types.SimpleNamespace(**values), scalar=self.dtype)
        self.geom = wt.make_struct(wt.GEOMETRY, self, scalar=self.dtype)
        k = self.kernels = types.SimpleNamespace()
        k.sums = wt.concrete(ring_sums_kernel, self.dtype)
        k.energy = wt.concrete(ring_energy_kernel, self.dtype)
        k.contact = wt.concrete(contact_force_kernel, self.dtype)
        k.forces = wt.concrete(generalized_force_kernel, self.dtype)
        k.euler = wt.concrete(symplectic_euler_kernel, self.dtype)
        k.step_fraction = wt.concrete(step_fraction_kernel, self.dtype)
        k.geometry = wt.concrete(ring_geometry_kernel, self.dtype)
        k.clearance = wt.concrete(min_clearance_kernel, self.dtype)
        k.goal_force = wt.concrete(goal_force_kernel, self.dtype)
        k.tracking = wt.concrete(state_tracking_loss_kernel, self.dtype)

    def dense_basis(self, table) -> np.ndarray:
        """The (K x n_ctrl) matrix of a (K x 4) basis table."""
        k, n = self.params.n_samples, self.params.n_ctrl
        out = np.zeros((k, n))
        w = table.numpy().astype(np.float64)
        first = self.first.numpy()
        for m in range(4):
            np.add.at(out, (np.arange(k), (first + m) % n), w[:, m])
        return out

    @property
    def kernel_args(self) -> dict:
        """The kernels' arguments this model holds: the constants and the geometry struct."""
        return {"model": self.model, "geom": self.geom}


@functools.lru_cache(maxsize=16)
def cached_model(params: RingParams = RingParams(), dtype: str = "float32") -> RingModel:
    return RingModel(params, DTYPES[dtype])
