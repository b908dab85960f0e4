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
from .contact import contact_sums, raster_contact, unpack_contact_sums
from .shape_energy import smoothness_density, stretch_density
from . import types as t
from .types import overload_all



@wp.kernel
def ring_sums_kernel(
    model: wp.array(dtype=Any),
    rest: wp.array(dtype=Any),
    weights: wp.array2d(dtype=Any),
    dweights: wp.array2d(dtype=Any),
    ddweights: wp.array2d(dtype=Any),
    first: wp.array(dtype=wp.int32),
    l_ref: wp.array(dtype=Any),
    kappa_ref: wp.array(dtype=Any),
    center: wp.array(dtype=Any),
    theta: wp.array(dtype=Any),
    scale: wp.array(dtype=Any),
    psi: wp.array2d(dtype=Any),
    goal: wp.array(dtype=Any),
    obs_center: wp.array2d(dtype=Any),
    obs_radius: wp.array2d(dtype=Any),
    obs_count: wp.array(dtype=wp.int32),
    alpha: wp.array2d(dtype=Any),
    alpha_raster: wp.array(dtype=Any),
    sdf: wp.array3d(dtype=Any),
    raster_id: wp.array(dtype=wp.int32),
    raster_origin: wp.array(dtype=Any),
    raster_res: wp.array(dtype=Any),
    area: wp.array(dtype=Any),
    soft_sum: wp.array(dtype=Any),
    u_barrier: wp.array(dtype=Any),
    e_smooth: wp.array(dtype=Any),
    e_stretch: wp.array(dtype=Any),
    e_goal_samples: wp.array(dtype=Any),
    stored: wp.array2d(dtype=Any),
):
    """Accumulate area, soft-clearance sum S, U_barrier, E_smooth, E_stretch and the samples'
    goal energy sum_j w_j E_goal(X_j - x_g) per robot (the energy report; a dynamics step gets A
    and S from the force pass)."""
    b, j = wp.tid()
    n_samples = weights.shape[0]
    w = type(scale[b])(1.0) / type(scale[b])(n_samples)
    a, a1, a2 = body_curve(rest, psi, b, j, weights, dweights, ddweights, first)
    an, an1, an2 = body_curve(rest, psi, b, (j + 1) % n_samples, weights, dweights, ddweights, first)
    s = scale[b]
    x = center[b] + rotate(theta[b], a) * s
    xt = rotate(theta[b], a1) * s
    wp.atomic_add(area, b, type(s)(0.5) * s * s * cross2(a, an))
    if j == 0:
        wp.atomic_add(soft_sum, b, wp.exp(-model[t.SOFT_KAPPA] * model[t.SOFT_DCAP]))
    sums = contact_sums(x, x - x, b, j, model, obs_center, obs_radius, obs_count, alpha, stored)
    stored[b, j] = sums
    energy, grad, soft, soft_grad, friction = unpack_contact_sums(sums)
    r_energy, r_grad, r_soft, r_soft_grad, r_friction = raster_contact(
        x, x - x, b, model, alpha_raster, sdf, raster_id, raster_origin, raster_res)
    energy += r_energy
    grad += r_grad
    soft += r_soft
    soft_grad += r_soft_grad
    friction += r_friction
    wp.atomic_add(soft_sum, b, soft)
    wp.atomic_add(u_barrier, b, w * wp.length(xt) * energy)
    wp.atomic_add(e_goal_samples, b, w * goal_energy(x - goal[b], model[t.GOAL_HUBER]))
    wp.atomic_add(e_smooth, b, w * smoothness_density(a1, a2, kappa_ref[j]))
    wp.atomic_add(e_stretch, b, w * stretch_density(a1, l_ref[j]))


overload_all(ring_sums_kernel, t.MODEL, t.GEOMETRY, t.CONFIG, ("goal", "aV"), t.WORLD, t.SUMS, ("stored", "a2S"))


@wp.kernel
def ring_energy_kernel(
    model: wp.array(dtype=Any),
    center: wp.array(dtype=Any),
    theta: wp.array(dtype=Any),
    scale: wp.array(dtype=Any),
    psi: wp.array2d(dtype=Any),
    p_center: wp.array(dtype=Any),
    p_theta: wp.array(dtype=Any),
    p_scale: wp.array(dtype=Any),
    p_psi: wp.array2d(dtype=Any),
    goal: wp.array(dtype=Any),
    beta: wp.array(dtype=Any),
    lam: wp.array(dtype=Any),
    area: wp.array(dtype=Any),
    soft_sum: wp.array(dtype=Any),
    u_barrier: wp.array(dtype=Any),
    e_smooth: wp.array(dtype=Any),
    e_stretch: wp.array(dtype=Any),
    e_goal_samples: wp.array(dtype=Any),
    energies: wp.array2d(dtype=Any),
):
    """Per-robot energy report (columns in :mod:`warp_kernels.types`), H = T + R."""
    b = wp.tid()
    half = type(scale[b])(0.5)
    n = psi.shape[1]
    e_target = half - half
    kin_psi = half - half
    for i in range(n):
        e_target += wp.dot(psi[b, i], psi[b, i])
        kin_psi += wp.dot(p_psi[b, i], p_psi[b, i])
    e_target = e_target / type(half)(n)
    kinetic = half * (
        wp.dot(p_center[b], p_center[b]) / model[t.M_O]
        + p_theta[b] * p_theta[b] / model[t.INERTIA]
        + p_scale[b] * p_scale[b] / model[t.M_S]
        + kin_psi / model[t.M_PSI]
    )
    dsoft = soft_clearance(soft_sum[b], model[t.SOFT_KAPPA])
    target = area_target(dsoft, model[t.AREA_ALPHA], model[t.AREA_BETA], model[t.A_REF])
    u_bulk = half * model[t.K_BULK] * (area[b] - target) * (area[b] - target)
    e_goal = goal_energy(center[b] - goal[b], model[t.GOAL_HUBER])
    if model[t.GOAL_PER_SAMPLE] > half:
        e_goal = e_goal_samples[b]
    e_obj = u_bulk + model[t.K_SMOOTH] * e_smooth[b] + model[t.K_STRETCH] * e_stretch[b] + model[t.K_TARGET] * e_target
    potential = beta[b] * e_goal + u_barrier[b] + lam[b] * e_obj
    energies[b, t.E_GOAL] = e_goal
    energies[b, t.U_BARRIER] = u_barrier[b]
    energies[b, t.U_BULK] = u_bulk
    energies[b, t.E_SMOOTH] = e_smooth[b]
    energies[b, t.E_STRETCH] = e_stretch[b]
    energies[b, t.E_TARGET] = e_target
    energies[b, t.KINETIC] = kinetic
    energies[b, t.POTENTIAL] = potential
    energies[b, t.HAMILTONIAN] = kinetic + potential
    energies[b, t.D_SOFT] = dsoft
    energies[b, t.AREA] = area[b]


overload_all(ring_energy_kernel, t.MODEL, t.STATE, ("goal", "aV"), ("beta", "aT"), ("lam", "aT"), t.SUMS,
             ("energies", "a2T"))
