"""Energies of the ring: per-sample sums (B x K launch) and per-robot totals (B launch).

Potential R(q) = beta ||c - x_g||^2 + U_barrier + lambda E_obj              (eq. 45)
  (with GOAL_PER_SAMPLE: beta sum_j w_j ||X_j - x_g||^2, the goal on every sample, Algorithm 1 line 9)
E_obj = U_bulk + k_smooth E_smooth + k_stretch E_stretch + k_target E_target (eqs. 40, 57-59)
U_barrier = sum_j w_j l_j sum_k alpha_k b(d_jk), w_j = 1/K, l_j = ||X'_j||     (eq. 38)
"""

from typing import Any

import warp as wp

from .bspline import body_curve, cross2, rotate
from .bulk import area_target, soft_clearance
from .goal import goal_energy
from .contact import sample_contact
from .shape_energy import smoothness_density, stretch_density
from . import types as t
from .types import overload_all



@wp.kernel
def ring_sums_kernel(model: Any, geom: Any, q: Any, ctl: Any, world: Any, alpha: wp.array2d(dtype=Any),
                     sums: Any, stored: wp.array2d(dtype=Any)):
    """Accumulate area, soft-clearance sum S, U_barrier, E_smooth, E_stretch and the samples'
    goal energy sum_j w_j E_goal(X_j - x_g) per robot (the energy report; a dynamics step gets A
    and S from the force pass)."""
    b, j = wp.tid()
    n_samples = geom.weights.shape[0]
    w = type(q.scale[b])(1.0) / type(q.scale[b])(n_samples)
    a, a1, a2 = body_curve(geom, q.psi, b, j)
    an, an1, an2 = body_curve(geom, q.psi, b, (j + 1) % n_samples)
    s = q.scale[b]
    x = q.center[b] + rotate(q.theta[b], a) * s
    xt = rotate(q.theta[b], a1) * s
    wp.atomic_add(sums.area, b, type(s)(0.5) * s * s * cross2(a, an))
    if j == 0:
        wp.atomic_add(sums.soft_sum, b, wp.exp(-model.soft_kappa * model.soft_dcap))
    energy, grad, soft, soft_grad, friction = sample_contact(x, x - x, b, j, model, ctl, world, alpha, stored)
    wp.atomic_add(sums.soft_sum, b, soft)
    wp.atomic_add(sums.u_barrier, b, w * wp.length(xt) * energy)
    wp.atomic_add(sums.e_goal_samples, b, w * goal_energy(x - ctl.goal[b], model.goal_huber))
    wp.atomic_add(sums.e_smooth, b, w * smoothness_density(a1, a2, geom.kappa_ref[j]))
    wp.atomic_add(sums.e_stretch, b, w * stretch_density(a1, geom.l_ref[j]))


overload_all(ring_sums_kernel, ("model", t.MODEL), ("geom", t.GEOMETRY), ("q", t.COORDS), ("ctl", t.CONTROLS),
             ("world", t.WORLD), ("alpha", "a2T"), ("sums", t.SUMS), ("stored", "a2S"))


@wp.kernel
def ring_energy_kernel(model: Any, q: Any, p: Any, ctl: Any, sums: Any,
                       energies: wp.array2d(dtype=Any)):
    """Per-robot energy report (columns in :mod:`warp_kernels.types`), H = T + R."""
    b = wp.tid()
    half = type(q.scale[b])(0.5)
    n = q.psi.shape[1]
    e_target = half - half
    kin_psi = half - half
    for i in range(n):
        e_target += wp.dot(q.psi[b, i], q.psi[b, i])
        kin_psi += wp.dot(p.psi[b, i], p.psi[b, i])
    e_target = e_target / type(half)(n)
    kinetic = half * (
        wp.dot(p.center[b], p.center[b]) / model.mass_center
        + p.theta[b] * p.theta[b] / model.inertia
        + p.scale[b] * p.scale[b] / model.mass_scale
        + kin_psi / model.mass_shape
    )
    dsoft = soft_clearance(sums.soft_sum[b], model.soft_kappa)
    target = area_target(dsoft, model.area_alpha, model.area_beta, model.a_ref)
    u_bulk = half * model.k_bulk * (sums.area[b] - target) * (sums.area[b] - target)
    e_goal = goal_energy(q.center[b] - ctl.goal[b], model.goal_huber)
    if model.goal_per_sample > half:
        e_goal = sums.e_goal_samples[b]
    e_obj = (u_bulk + model.k_smooth * sums.e_smooth[b] + model.k_stretch * sums.e_stretch[b]
             + model.k_target * e_target)
    potential = ctl.beta[b] * e_goal + sums.u_barrier[b] + ctl.lam[b] * e_obj
    energies[b, t.E_GOAL] = e_goal
    energies[b, t.U_BARRIER] = sums.u_barrier[b]
    energies[b, t.U_BULK] = u_bulk
    energies[b, t.E_SMOOTH] = sums.e_smooth[b]
    energies[b, t.E_STRETCH] = sums.e_stretch[b]
    energies[b, t.E_TARGET] = e_target
    energies[b, t.KINETIC] = kinetic
    energies[b, t.POTENTIAL] = potential
    energies[b, t.HAMILTONIAN] = kinetic + potential
    energies[b, t.D_SOFT] = dsoft
    energies[b, t.AREA] = sums.area[b]


overload_all(ring_energy_kernel, ("model", t.MODEL), ("q", t.COORDS), ("p", t.COORDS), ("ctl", t.CONTROLS),
             ("sums", t.SUMS), ("energies", "a2T"))
