"""Port-Hamiltonian symplectic (semi-implicit) Euler step (paper eqs. 68-69, Alg. 3 lines 18-20).

p' = p + tau (F - Gamma M^-1 p + u) + iota,   q' = q + tau M^-1 p'
with F = -dR/dq + friction from :mod:`warp_kernels.generalized_force`, and iota an optional
momentum impulse on the centre per step (zero in the navigator; the teacher's rollouts draw the
robustness levels' velocity kicks into it, m * kick).
Gamma = diag(gamma_o + mu, gamma_theta, gamma_s, gamma_psi): mu is the FPE friction of
eq. 46 (Gamma_f = mu I on the centre). The port u acts on the centre momentum.
The scale is clamped to [s_min, s_max] (outward momentum dropped). A robot whose new state
would not be finite keeps its old state with zero momentum and gets ``numerical = 1``;
an inactive robot (``active = 0``) is copied unchanged.
``eta`` (B,) scales the step (momenta and displacement) by the fraction that
:mod:`warp_kernels.conservative_advance` proved safe; at 1 it is the plain step.
"""

from typing import Any

import warp as wp

from . import types as t
from .types import overload_all


@wp.func
def euler_rigid(model: Any, q: Any, p: Any, f: Any, ctl: Any, impulse: wp.array(dtype=Any), b: int):
    """The step's new rigid momenta and coordinates (p_o, p_theta, p_s, o, theta, s) of robot b: eqs. 68-69 on the
    centre (friction mu, port, impulse), orientation and scale (clamped to [s_min, s_max], outward momentum
    dropped). The one formula the integrator and the conservative advancement both use."""
    dt = model.dt
    zero = dt - dt
    m_o = model.mass_center
    m_th = model.inertia
    m_s = model.mass_scale
    fo = f.center[b] - p.center[b] * ((model.gamma_center + ctl.mu[b]) / m_o) + ctl.port[b]
    fth = f.theta[b] - model.gamma_theta * p.theta[b] / m_th
    fs = f.scale[b] - model.gamma_scale * p.scale[b] / m_s
    po = p.center[b] + fo * dt + impulse[b]
    pth = p.theta[b] + fth * dt
    ps = p.scale[b] + fs * dt
    o_new = q.center[b] + po * (dt / m_o)
    th_new = q.theta[b] + pth * dt / m_th
    s_raw = q.scale[b] + ps * dt / m_s
    s_new = wp.clamp(s_raw, model.s_min, model.s_max)
    if s_raw < model.s_min and ps < zero:
        ps = zero
    if s_raw > model.s_max and ps > zero:
        ps = zero
    return po, pth, ps, o_new, th_new, s_new


@wp.func
def euler_shape_momentum(model: Any, p: Any, f: Any, b: int, i: int):
    """The step's new momentum of shape offset psi_i (eq. 68); psi_i moves by it times tau / m_psi."""
    return p.psi[b, i] + (f.psi[b, i] - p.psi[b, i] * (model.gamma_shape / model.mass_shape)) * model.dt


@wp.kernel
def symplectic_euler_kernel(model: Any, q: Any, p: Any, f: Any, ctl: Any, impulse: wp.array(dtype=Any),
                            eta: wp.array(dtype=Any), q_out: Any, p_out: Any, numerical: wp.array(dtype=wp.int32)):
    b = wp.tid()
    dt = model.dt
    n = q.psi.shape[1]
    zero = dt - dt
    one = zero + type(dt)(1.0)
    m_o = model.mass_center
    m_th = model.inertia
    m_psi = model.mass_shape

    po, pth, ps, o_new, th_new, s_new = euler_rigid(model, q, p, f, ctl, impulse, b)
    frac = eta[b]   # conservative advancement's fraction (1: the plain step, bit for bit)
    if frac < one:
        po = po * frac
        pth = pth * frac
        ps = ps * frac
        o_new = q.center[b] + po * (dt / m_o)
        th_new = q.theta[b] + pth * dt / m_th
        s_new = q.scale[b] + (s_new - q.scale[b]) * frac

    bad = int(0)
    if not (wp.isfinite(o_new) and wp.isfinite(po) and wp.isfinite(th_new) and wp.isfinite(pth)):
        bad += 1
    if not (wp.isfinite(s_new) and wp.isfinite(ps)):
        bad += 1
    for i in range(n):
        pp = euler_shape_momentum(model, p, f, b, i) * frac
        qq = q.psi[b, i] + pp * (dt / m_psi)
        if not (wp.isfinite(pp) and wp.isfinite(qq)):
            bad += 1

    if ctl.active[b] == 0 or bad > 0:
        q_out.center[b] = q.center[b]
        q_out.theta[b] = q.theta[b]
        q_out.scale[b] = q.scale[b]
        if ctl.active[b] == 0:
            p_out.center[b] = p.center[b]
            p_out.theta[b] = p.theta[b]
            p_out.scale[b] = p.scale[b]
        else:
            p_out.center[b] = p.center[b] - p.center[b]
            p_out.theta[b] = zero
            p_out.scale[b] = zero
        for i in range(n):
            q_out.psi[b, i] = q.psi[b, i]
            if ctl.active[b] == 0:
                p_out.psi[b, i] = p.psi[b, i]
            else:
                p_out.psi[b, i] = p.psi[b, i] - p.psi[b, i]
        if bad > 0:
            numerical[b] = 1
        return

    q_out.center[b] = o_new
    q_out.theta[b] = th_new
    q_out.scale[b] = s_new
    p_out.center[b] = po
    p_out.theta[b] = pth
    p_out.scale[b] = ps
    for i in range(n):
        pp = euler_shape_momentum(model, p, f, b, i) * frac
        q_out.psi[b, i] = q.psi[b, i] + pp * (dt / m_psi)
        p_out.psi[b, i] = pp


overload_all(symplectic_euler_kernel, ("model", t.MODEL), ("q", t.COORDS), ("p", t.COORDS), ("f", t.COORDS),
             ("ctl", t.CONTROLS), ("impulse", "aV"), ("eta", "aT"), ("q_out", t.COORDS), ("p_out", t.COORDS),
             ("numerical", "ai"))
