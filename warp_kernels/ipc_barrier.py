"""IPC log barrier b(d) (paper eq. 39) with a finite, C2 continuation for d <= d_c.

b(d)  = -(d - d_hat)^2 log(d / d_hat)          for d_c <= d < d_hat
b(d)  = 0                                        for d >= d_hat
b(d)  = second-order Taylor expansion at d_c     for d < d_c   (our choice, see docs)

The paper's "V_penalty for d <= 0" is replaced by the Taylor continuation so that energy,
force and their adjoints stay finite and smooth for any penetration depth; a penetration
is a collision event for the navigator, never a NaN.

The barrier is written once: :func:`ipc_barrier_log_terms` holds the formulas of the log branch
and :func:`ipc_barrier_grad_hess` the branch logic; :func:`ipc_barrier`,
:func:`ipc_barrier_grad` and :func:`ipc_barrier_and_grad` select from it.
"""

from typing import Any

import warp as wp

from .types import overload_all


@wp.func
def barrier_active(d: Any, dhat: Any):
    """Whether a distance lies in the barrier's support d < d_hat (b, b' and b'' vanish beyond)."""
    return d < dhat


@wp.func
def ipc_barrier_log_terms(d: Any, dhat: Any):
    """(b, b', b'') of the exact branch, valid for 0 < d < d_hat, sharing one logarithm:
    b = -(d - d_hat)^2 ln(d/d_hat), b' = (d_hat - d) q with q = 2 ln(d/d_hat) - d_hat/d + 1, and
    b'' = -q + (d_hat - d)(2/d + d_hat/d^2)."""
    one = type(d)(1.0)
    two = type(d)(2.0)
    lg = wp.log(d / dhat)
    e = d - dhat
    q = two * lg - dhat / d + one
    return -e * e * lg, -e * q, -q - e * (two / d + dhat / (d * d))


@wp.func
def ipc_barrier_grad_hess(d: Any, dhat: Any, dc: Any):
    """(b(d), b'(d), b''(d)) of eq. 39 with the quadratic continuation below d_c (the contact
    adjoint's hot path, and the one source of the others)."""
    zero = type(d)(0.0)
    if d >= dhat:
        return zero, zero, zero
    if d >= dc:
        bv, bg, bh = ipc_barrier_log_terms(d, dhat)
        return bv, bg, bh
    e = d - dc
    b0, g, h = ipc_barrier_log_terms(dc, dhat)
    return b0 + g * e + type(d)(0.5) * h * e * e, g + h * e, h


@wp.func
def ipc_barrier(d: Any, dhat: Any, dc: Any):
    """b(d) of eq. 39 with the quadratic continuation below d_c."""
    bv, bg, bh = ipc_barrier_grad_hess(d, dhat, dc)
    return bv


@wp.func
def ipc_barrier_grad(d: Any, dhat: Any, dc: Any):
    """b'(d), matching :func:`ipc_barrier` everywhere."""
    bv, bg, bh = ipc_barrier_grad_hess(d, dhat, dc)
    return bg


@wp.func
def ipc_barrier_and_grad(d: Any, dhat: Any, dc: Any):
    """(b(d), b'(d)) sharing one logarithm (the contact loop's hot path)."""
    bv, bg, bh = ipc_barrier_grad_hess(d, dhat, dc)
    return bv, bg


@wp.kernel
def ipc_barrier_kernel(
    d: wp.array(dtype=Any),
    dhat: Any,
    dc: Any,
    energy: wp.array(dtype=Any),
    grad: wp.array(dtype=Any),
):
    """Element-wise b(d) and b'(d) (the numpy API and the closed-form tests use it)."""
    i = wp.tid()
    energy[i] = ipc_barrier(d[i], dhat, dc)
    grad[i] = ipc_barrier_grad(d[i], dhat, dc)


overload_all(ipc_barrier_kernel, ("d", "aT"), ("dhat", "T"), ("dc", "T"), ("energy", "aT"), ("grad", "aT"))
