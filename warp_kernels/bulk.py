"""Adaptive bulk energy (paper eqs. 40-41) and the soft minimum clearance it uses.

A_target = [alpha + (1 - alpha) tanh(beta max(d_min, 0))] A_ref. We use a soft minimum
d_soft = -ln(S)/kappa in place of the hard min, so the energy is differentiable and its force
is exact:  S = exp(-kappa d_cap) + sum_jk [exp(-kappa max(d_jk, -d_clip)) - exp(-kappa d_cap)]_+ .
Pairs farther than d_cap contribute exactly nothing (so kernels skip them), the clip guards
against overflow, and d_soft <= min(d_min, d_cap), tending to it as kappa grows.
"""

from typing import Any

import warp as wp


@wp.func
def soft_clearance_term_and_grad(d: Any, kappa: Any, dclip: Any, dcap: Any):
    """One pair's contribution to S, [exp(-kappa max(d, -d_clip)) - exp(-kappa d_cap)]_+, and its
    derivative in d, sharing one exponential."""
    zero = type(d)(0.0)
    if d >= dcap:
        return zero, zero
    if d > -dclip:
        ex = wp.exp(-kappa * d)
        return ex - wp.exp(-kappa * dcap), -kappa * ex
    return wp.exp(kappa * dclip) - wp.exp(-kappa * dcap), zero


@wp.func
def soft_clearance_term_grad_hess(d: Any, kappa: Any, dclip: Any, dcap: Any):
    """:func:`soft_clearance_term_and_grad` and the second derivative in d."""
    zero = type(d)(0.0)
    if d >= dcap:
        return zero, zero, zero
    if d > -dclip:
        ex = wp.exp(-kappa * d)
        return ex - wp.exp(-kappa * dcap), -kappa * ex, kappa * kappa * ex
    return wp.exp(kappa * dclip) - wp.exp(-kappa * dcap), zero, zero


@wp.func
def soft_clearance(total: Any, kappa: Any):
    """d_soft = -ln(S) / kappa."""
    return -wp.log(total) / kappa


@wp.func
def area_target(dsoft: Any, alpha: Any, beta: Any, aref: Any):
    """A_target of eq. 41."""
    one = type(dsoft)(1.0)
    return (alpha + (one - alpha) * wp.tanh(beta * wp.max(dsoft, type(dsoft)(0.0)))) * aref


@wp.func
def area_target_grad(dsoft: Any, alpha: Any, beta: Any, aref: Any):
    """dA_target / dd_soft."""
    one = type(dsoft)(1.0)
    if dsoft > type(dsoft)(0.0):
        t = wp.tanh(beta * dsoft)
        return (one - alpha) * beta * (one - t * t) * aref
    return type(dsoft)(0.0)


@wp.func
def shoelace_area_grad(prev: Any, nxt: Any):
    """d/dX_j of A = 1/2 sum_j X_j x X_{j+1}: 1/2 (dy, -dx) with d = X_{j+1} - X_{j-1}."""
    d = nxt - prev
    return wp.vector(d[1], -d[0]) * type(d[0])(0.5)
