"""Port-Hamiltonian symplectic (semi-implicit) Euler step (paper eqs. 68-69, Alg. 3 lines 18-20).

p' = p + tau (F - Gamma M^-1 p + u),   q' = q + tau M^-1 p'
with F = -dR/dq + friction from :mod:`warp_kernels.generalized_force`.
Gamma = diag(gamma_o + mu, gamma_theta, gamma_s, gamma_psi): mu is the FPE friction of
eq. 46 (Gamma_f = mu I on the centre). The port u acts on the centre momentum.
The scale is clamped to [s_min, s_max] (outward momentum dropped). A robot whose new state
would not be finite keeps its old state with zero momentum and gets ``numerical = 1``;
an inactive robot (``active = 0``) is copied unchanged.
"""

from typing import Any

import warp as wp

from . import types as t
from .types import overload_all


@wp.kernel
def symplectic_euler_kernel(
    model: wp.array(dtype=Any),
    center: wp.array(dtype=Any),
    theta: wp.array(dtype=Any),
    scale: wp.array(dtype=Any),
    psi: wp.array2d(dtype=Any),
    p_center: wp.array(dtype=Any),
    p_theta: wp.array(dtype=Any),
    p_scale: wp.array(dtype=Any),
    p_psi: wp.array2d(dtype=Any),
    f_center: wp.array(dtype=Any),
    f_theta: wp.array(dtype=Any),
    f_scale: wp.array(dtype=Any),
    f_psi: wp.array2d(dtype=Any),
    mu: wp.array(dtype=Any),
    port: wp.array(dtype=Any),
    active: wp.array(dtype=wp.int32),
    center_out: wp.array(dtype=Any),
    theta_out: wp.array(dtype=Any),
    scale_out: wp.array(dtype=Any),
    psi_out: wp.array2d(dtype=Any),
    p_center_out: wp.array(dtype=Any),
    p_theta_out: wp.array(dtype=Any),
    p_scale_out: wp.array(dtype=Any),
    p_psi_out: wp.array2d(dtype=Any),
    numerical: wp.array(dtype=wp.int32),
):
    b = wp.tid()
    dt = model[t.DT]
    n = psi.shape[1]
    zero = dt - dt
    m_o = model[t.M_O]
    m_th = model[t.INERTIA]
    m_s = model[t.M_S]
    m_psi = model[t.M_PSI]

    fo = f_center[b] - p_center[b] * ((model[t.GAMMA_O] + mu[b]) / m_o) + port[b]
    fth = f_theta[b] - model[t.GAMMA_TH] * p_theta[b] / m_th
    fs = f_scale[b] - model[t.GAMMA_S] * p_scale[b] / m_s
    po = p_center[b] + fo * dt
    pth = p_theta[b] + fth * dt
    ps = p_scale[b] + fs * dt
    o_new = center[b] + po * (dt / m_o)
    th_new = theta[b] + pth * dt / m_th
    s_raw = scale[b] + ps * dt / m_s
    s_new = wp.clamp(s_raw, model[t.S_MIN], model[t.S_MAX])
    if s_raw < model[t.S_MIN] and ps < zero:
        ps = zero
    if s_raw > model[t.S_MAX] and ps > zero:
        ps = zero

    bad = int(0)
    if not (wp.isfinite(o_new) and wp.isfinite(po) and wp.isfinite(th_new) and wp.isfinite(pth)):
        bad += 1
    if not (wp.isfinite(s_new) and wp.isfinite(ps)):
        bad += 1
    for i in range(n):
        pp = p_psi[b, i] + (f_psi[b, i] - p_psi[b, i] * (model[t.GAMMA_PSI] / m_psi)) * dt
        qq = psi[b, i] + pp * (dt / m_psi)
        if not (wp.isfinite(pp) and wp.isfinite(qq)):
            bad += 1

    if active[b] == 0 or bad > 0:
        center_out[b] = center[b]
        theta_out[b] = theta[b]
        scale_out[b] = scale[b]
        if active[b] == 0:
            p_center_out[b] = p_center[b]
            p_theta_out[b] = p_theta[b]
            p_scale_out[b] = p_scale[b]
        else:
            p_center_out[b] = p_center[b] - p_center[b]
            p_theta_out[b] = zero
            p_scale_out[b] = zero
        for i in range(n):
            psi_out[b, i] = psi[b, i]
            if active[b] == 0:
                p_psi_out[b, i] = p_psi[b, i]
            else:
                p_psi_out[b, i] = p_psi[b, i] - p_psi[b, i]
        if bad > 0:
            numerical[b] = 1
        return

    center_out[b] = o_new
    theta_out[b] = th_new
    scale_out[b] = s_new
    p_center_out[b] = po
    p_theta_out[b] = pth
    p_scale_out[b] = ps
    for i in range(n):
        pp = p_psi[b, i] + (f_psi[b, i] - p_psi[b, i] * (model[t.GAMMA_PSI] / m_psi)) * dt
        psi_out[b, i] = psi[b, i] + pp * (dt / m_psi)
        p_psi_out[b, i] = pp


overload_all(symplectic_euler_kernel, t.MODEL, t.STATE, t.FORCES, ("mu", "aT"), ("port", "aV"), ("active", "ai"),
             t.suffixed(t.STATE, "_out"), ("numerical", "ai"))
