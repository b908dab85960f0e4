"""Generalized forces by virtual work (paper eqs. 42-44, Algorithm 1 lines 6-12).

Each sample j turns the gradients of the sample-based energies into a force f_j = -dU/dX_j
(barrier, bulk through area and soft clearance) plus contact friction, and a tangent force
fT_j = -dU/dX'_j (the barrier's length weight l_j). They map to the coordinates with
  dX_j/do = I,  dX_j/dtheta = J (X_j - o),  dX_j/ds = (X_j - o)/s,  dX_j/dpsi_i = s R B_ji
(and the same with X'_j, dB_ji for fT_j); the body-frame shape energies map to psi directly.
Damping, FPE friction mu and the port are added by the integrator.
"""

from typing import Any

import warp as wp

from .bspline import body_curve, perp, rotate, rotate_transpose
from .bulk import area_target, area_target_grad, shoelace_area_grad, soft_clearance
from .contact import contact_sums
from .goal import goal_energy_grad
from .ring_energy import GEOMETRY_CODES, MOMENTUM_CODES, STATE_CODES, WORLD_CODES
from .shape_energy import smoothness_density_grad, stretch_density_grad
from . import types as t
from .types import overload_all


@wp.kernel
def generalized_force_kernel(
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
    p_center: wp.array(dtype=Any),
    p_theta: wp.array(dtype=Any),
    p_scale: wp.array(dtype=Any),
    p_psi: wp.array2d(dtype=Any),
    obs_center: wp.array2d(dtype=Any),
    obs_radius: wp.array2d(dtype=Any),
    obs_count: wp.array(dtype=wp.int32),
    alpha: wp.array2d(dtype=Any),
    alpha_raster: wp.array(dtype=Any),
    sdf: wp.array3d(dtype=Any),
    raster_id: wp.array(dtype=wp.int32),
    raster_origin: wp.array(dtype=Any),
    raster_res: wp.array(dtype=Any),
    goal: wp.array(dtype=Any),
    beta: wp.array(dtype=Any),
    lam: wp.array(dtype=Any),
    area: wp.array(dtype=Any),
    soft_sum: wp.array(dtype=Any),
    f_center: wp.array(dtype=Any),
    f_theta: wp.array(dtype=Any),
    f_scale: wp.array(dtype=Any),
    f_psi: wp.array2d(dtype=Any),
):
    """Accumulate the conservative and friction generalized forces (F_o, tau, F_s, F_psi) of one step.

    Thread j also adds the per-robot terms: the goal force -beta dE_goal/do (j = 0) and the
    target-shape force on control point i = j (j < n_ctrl).
    """
    b, j = wp.tid()
    n_samples = weights.shape[0]
    n = rest.shape[0]
    s = scale[b]
    th = theta[b]
    one = type(s)(1.0)
    w = one / type(s)(n_samples)
    a, a1, a2 = body_curve(rest, psi, b, j, weights, dweights, ddweights, first)
    ap, ap1, ap2 = body_curve(rest, psi, b, (j + n_samples - 1) % n_samples, weights, dweights, ddweights, first)
    an, an1, an2 = body_curve(rest, psi, b, (j + 1) % n_samples, weights, dweights, ddweights, first)
    rel = rotate(th, a) * s
    x = center[b] + rel
    xt = rotate(th, a1) * s
    length = wp.length(xt)

    # velocity of the sample (for friction)
    psidot = a - a
    for m in range(4):
        psidot += p_psi[b, (first[j] + m) % n] * weights[j, m]
    v = (
        p_center[b] / model[t.M_O]
        + perp(rel) * (p_theta[b] / model[t.INERTIA])
        + rel * (p_scale[b] / (model[t.M_S] * s))
        + rotate(th, psidot) * (s / model[t.M_PSI])
    )

    energy, grad, soft, soft_grad, friction = contact_sums(
        x, v, b, model, obs_center, obs_radius, obs_count, alpha, alpha_raster,
        sdf, raster_id, raster_origin, raster_res,
    )

    # bulk energy lambda k/2 (A - A_target(d_soft))^2 through area and soft clearance
    kappa = model[t.SOFT_KAPPA]
    total = soft_sum[b]
    dsoft = soft_clearance(total, kappa)
    target = area_target(dsoft, model[t.AREA_ALPHA], model[t.AREA_BETA], model[t.A_REF])
    dtarget = area_target_grad(dsoft, model[t.AREA_ALPHA], model[t.AREA_BETA], model[t.A_REF])
    coeff = lam[b] * model[t.K_BULK] * (area[b] - target)
    ddsoft_dx = soft_grad * (-one / (kappa * total))
    grad_x = grad * (w * length) + (
        shoelace_area_grad(rotate(th, ap) * s, rotate(th, an) * s) - ddsoft_dx * dtarget
    ) * coeff
    grad_t = wp.normalize(xt) * (w * energy)

    force = -grad_x - friction * (model[t.CONTACT_MU] * w * length)
    force_t = -grad_t

    wp.atomic_add(f_center, b, force)
    if j == 0:
        wp.atomic_add(f_center, b, -goal_energy_grad(center[b] - goal[b], model[t.GOAL_HUBER]) * beta[b])
    wp.atomic_add(f_theta, b, wp.dot(force, perp(rel)) + wp.dot(force_t, perp(xt)))
    wp.atomic_add(f_scale, b, (wp.dot(force, rel) + wp.dot(force_t, xt)) / s)

    # body-frame shape energies lambda (k_smooth E_smooth + k_stretch E_stretch)
    g1, g2 = smoothness_density_grad(a1, a2, kappa_ref[j])
    gs = stretch_density_grad(a1, l_ref[j])
    g_a1 = (g1 * model[t.K_SMOOTH] + gs * model[t.K_STRETCH]) * (w * lam[b])
    g_a2 = g2 * (model[t.K_SMOOTH] * w * lam[b])
    fb = rotate_transpose(th, force) * s
    fbt = rotate_transpose(th, force_t) * s
    for m in range(4):
        i = (first[j] + m) % n
        contribution = fb * weights[j, m] + (fbt - g_a1) * dweights[j, m] - g_a2 * ddweights[j, m]
        wp.atomic_add(f_psi, b, i, contribution)
    if j < n:
        wp.atomic_add(f_psi, b, j, psi[b, j] * (-type(s)(2.0) * lam[b] * model[t.K_TARGET] / type(s)(n)))


overload_all(
    generalized_force_kernel,
    ["aT"] + GEOMETRY_CODES + STATE_CODES + MOMENTUM_CODES + WORLD_CODES + ["aV", "aT", "aT", "aT", "aT", "aV", "aT", "aT", "a2V"],
)
