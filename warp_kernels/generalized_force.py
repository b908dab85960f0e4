"""Generalized forces by virtual work (paper eqs. 42-44, Algorithm 1 lines 6-12).

Each sample j turns the gradients of the sample-based energies into a force f_j = -dU/dX_j
(barrier, bulk through area and soft clearance) plus contact friction, and a tangent force
fT_j = -dU/dX'_j (the barrier's length weight l_j). They map to the coordinates with
  dX_j/do = I,  dX_j/dtheta = J (X_j - o),  dX_j/ds = (X_j - o)/s,  dX_j/dpsi_i = s R B_ji
(and the same with X'_j, dB_ji for fT_j); the body-frame shape energies map to psi directly.
Damping, FPE friction mu and the port are added by the integrator.

One pass over the sample-obstacle pairs (``contact_force_kernel``, one thread per sample) writes
each sample's world-frame forces and the totals A and S; the bulk force
-lambda k (A - A_target(d_soft)) [dA/dX_j - A_target'(d_soft) dd_soft/dX_j] needs those totals
(d_soft = -ln S / kappa), so the sample pass stores dA/dX_j and dS_j/dX_j, and
``generalized_force_kernel`` (one thread per robot) adds the bulk force with its per-robot
coefficients and maps every sample's force to the coordinates once.
"""

from typing import Any

import warp as wp

from .bspline import body_curve, body_point, cross2, perp, rotate_cs, rotate_cs_transpose, wrap_index
from .bulk import area_target, area_target_grad, shoelace_area_grad, soft_clearance
from .contact import sample_contact
from .goal import goal_energy_grad
from .shape_energy import smoothness_density_grad, stretch_density_grad
from . import types as t
from .types import overload_all



@wp.kernel
def contact_force_kernel(model: Any, geom: Any, q: Any, p: Any, ctl: Any, world: Any,
                         alpha: wp.array2d(dtype=Any), sums: Any, samples: Any, stored: wp.array2d(dtype=Any)):
    """Sample j: X_j - o, X'_j, the barrier + friction force on X_j and on X'_j (Algorithm 1
    lines 4-10), dA/dX_j, dS_j/dX_j and the shape-energy gradients w.r.t. A'_j, A''_j; adds its
    share of the area A and of S (accumulated; zero them first)."""
    b, j = wp.tid()
    n_samples = geom.weights.shape[0]
    n = geom.rest.shape[0]
    s = q.scale[b]
    c = wp.cos(q.theta[b])
    sn = wp.sin(q.theta[b])
    w = type(s)(1.0) / type(s)(n_samples)
    a, a1, a2 = body_curve(geom, q.psi, b, j)
    ap = body_point(geom, q.psi, b, wrap_index(j + n_samples - 1, n_samples))
    an = body_point(geom, q.psi, b, wrap_index(j + 1, n_samples))
    rj = rotate_cs(c, sn, a) * s
    x = q.center[b] + rj
    xt = rotate_cs(c, sn, a1) * s
    length = wp.length(xt)

    # velocity of the sample (for friction)
    psidot = a - a
    for m in range(4):
        psidot += p.psi[b, wrap_index(geom.first[j] + m, n)] * geom.weights[j, m]
    v = (
        p.center[b] / model.mass_center
        + perp(rj) * (p.theta[b] / model.inertia)
        + rj * (p.scale[b] / (model.mass_scale * s))
        + rotate_cs(c, sn, psidot) * (s / model.mass_shape)
    )

    energy, grad, soft, soft_grad, friction = sample_contact(x, v, b, j, model, ctl, world, alpha, stored)

    # totals for the bulk energy: shoelace area and soft-clearance sum (with its floor term)
    wp.atomic_add(sums.area, b, type(s)(0.5) * s * s * cross2(a, an))
    wp.atomic_add(sums.soft_sum, b, soft)
    if j == 0:
        wp.atomic_add(sums.soft_sum, b, wp.exp(-model.soft_kappa * model.soft_dcap))

    # body-frame shape energies lambda (k_smooth E_smooth + k_stretch E_stretch)
    g1, g2 = smoothness_density_grad(a1, a2, geom.kappa_ref[j])
    gs = stretch_density_grad(a1, geom.l_ref[j])

    samples.rel[b, j] = rj
    samples.tangent[b, j] = xt
    # barrier (through X_j and its length weight l_j = |X'_j|) and contact friction
    samples.f_direct[b, j] = -grad * (w * length) - friction * (model.contact_mu * w * length)
    samples.f_tangent[b, j] = -wp.normalize(xt) * (w * energy)
    samples.g_area[b, j] = shoelace_area_grad(rotate_cs(c, sn, ap) * s, rotate_cs(c, sn, an) * s)
    samples.g_soft[b, j] = soft_grad
    samples.g_a1[b, j] = (g1 * model.k_smooth + gs * model.k_stretch) * (w * ctl.lam[b])
    samples.g_a2[b, j] = g2 * (model.k_smooth * w * ctl.lam[b])


overload_all(contact_force_kernel, ("model", t.MODEL), ("geom", t.GEOMETRY), ("q", t.COORDS), ("p", t.COORDS),
             ("ctl", t.CONTROLS), ("world", t.WORLD), ("alpha", "a2T"), ("sums", t.SUMS), ("samples", t.SAMPLES),
             ("stored", "a2S"))


@wp.kernel
def generalized_force_kernel(model: Any, geom: Any, q: Any, ctl: Any, sums: Any, samples: Any, f: Any):
    """Generalized forces (F_o, tau, F_s, F_psi) of one robot by virtual work (eqs. 42-44): per
    sample f_j = f_direct_j - lambda k (A - A_target) [dA/dX_j + A_target' dS_j/dX_j / (kappa S)],
    plus the goal force -beta dE_goal/do (or, with GOAL_PER_SAMPLE, -beta w_j dE_goal/dX_j on
    every sample) and the target-shape force, into ``f``. ``f.psi`` must be zeroed."""
    b = wp.tid()
    n_samples = geom.weights.shape[0]
    n = q.psi.shape[1]
    s = q.scale[b]
    c = wp.cos(q.theta[b])
    sn = wp.sin(q.theta[b])
    kappa = model.soft_kappa
    total = sums.soft_sum[b]
    dsoft = soft_clearance(total, kappa)
    target = area_target(dsoft, model.area_alpha, model.area_beta, model.a_ref)
    dtarget = area_target_grad(dsoft, model.area_alpha, model.area_beta, model.a_ref)
    coeff = ctl.lam[b] * model.k_bulk * (sums.area[b] - target)
    ca = -coeff
    cs = -coeff * dtarget / (kappa * total)
    per_sample = model.goal_per_sample > type(s)(0.5)
    w = type(s)(1.0) / type(s)(n_samples)
    fo = -goal_energy_grad(q.center[b] - ctl.goal[b], model.goal_huber) * ctl.beta[b]
    if per_sample:
        fo = fo - fo
    fth = s - s
    fs = s - s
    for j in range(n_samples):
        fj = samples.f_direct[b, j] + samples.g_area[b, j] * ca + samples.g_soft[b, j] * cs
        if per_sample:  # the goal force on sample j (Algorithm 1 line 9): -beta w_j dE_goal/dX_j
            fj = fj - goal_energy_grad(q.center[b] + samples.rel[b, j] - ctl.goal[b], model.goal_huber) * (
                ctl.beta[b] * w)
        ft = samples.f_tangent[b, j]
        r = samples.rel[b, j]
        xt = samples.tangent[b, j]
        fo += fj
        fth += wp.dot(fj, perp(r)) + wp.dot(ft, perp(xt))
        fs += (wp.dot(fj, r) + wp.dot(ft, xt)) / s
        fb = rotate_cs_transpose(c, sn, fj) * s
        fbt = rotate_cs_transpose(c, sn, ft) * s
        for m in range(4):
            contribution = (fb * geom.weights[j, m] + (fbt - samples.g_a1[b, j]) * geom.dweights[j, m]
                            - samples.g_a2[b, j] * geom.ddweights[j, m])
            wp.atomic_add(f.psi, b, wrap_index(geom.first[j] + m, n), contribution)
    for i in range(n):
        wp.atomic_add(f.psi, b, i, q.psi[b, i] * (-type(s)(2.0) * ctl.lam[b] * model.k_target / type(s)(n)))
    f.center[b] = fo
    f.theta[b] = fth
    f.scale[b] = fs


overload_all(generalized_force_kernel, ("model", t.MODEL), ("geom", t.GEOMETRY), ("q", t.COORDS), ("ctl", t.CONTROLS),
             ("sums", t.SUMS), ("samples", t.SAMPLES), ("f", t.COORDS))
