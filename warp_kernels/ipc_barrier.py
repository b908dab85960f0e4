"""IPC log barrier b(d) (paper eq. 39) with a finite, C2 continuation for d <= d_c.

b(d)  = -(d - d_hat)^2 log(d / d_hat)          for d_c <= d < d_hat
b(d)  = 0                                        for d >= d_hat
b(d)  = second-order Taylor expansion at d_c     for d < d_c   (our choice, see docs)

The paper's "V_penalty for d <= 0" is replaced by the Taylor continuation so that energy,
force and their adjoints stay finite and smooth for any penetration depth; a penetration
is a collision event for the navigator, never a NaN.
"""

from typing import Any

import warp as wp

from .types import overload_all


@wp.func
def ipc_barrier_log(d: Any, dhat: Any):
    """Exact barrier branch, valid for 0 < d < d_hat."""
    return -(d - dhat) * (d - dhat) * wp.log(d / dhat)


@wp.func
def ipc_barrier_log_grad(d: Any, dhat: Any):
    """b'(d) = (d_hat - d)(2 ln(d/d_hat) - d_hat/d + 1) on 0 < d < d_hat."""
    one = type(d)(1.0)
    return (dhat - d) * (type(d)(2.0) * wp.log(d / dhat) - dhat / d + one)


@wp.func
def ipc_barrier_log_hess(d: Any, dhat: Any):
    """b''(d) on 0 < d < d_hat."""
    one = type(d)(1.0)
    two = type(d)(2.0)
    return -(two * wp.log(d / dhat) - dhat / d + one) + (dhat - d) * (two / d + dhat / (d * d))


@wp.func
def ipc_barrier(d: Any, dhat: Any, dc: Any):
    """b(d) of eq. 39 with the quadratic continuation below d_c."""
    if d >= dhat:
        return type(d)(0.0)
    if d >= dc:
        return ipc_barrier_log(d, dhat)
    e = d - dc
    return ipc_barrier_log(dc, dhat) + ipc_barrier_log_grad(dc, dhat) * e + type(d)(0.5) * ipc_barrier_log_hess(dc, dhat) * e * e


@wp.func
def ipc_barrier_grad(d: Any, dhat: Any, dc: Any):
    """b'(d), matching :func:`ipc_barrier` everywhere."""
    if d >= dhat:
        return type(d)(0.0)
    if d >= dc:
        return ipc_barrier_log_grad(d, dhat)
    return ipc_barrier_log_grad(dc, dhat) + ipc_barrier_log_hess(dc, dhat) * (d - dc)


@wp.func
def ipc_barrier_and_grad(d: Any, dhat: Any, dc: Any):
    """(b(d), b'(d)) sharing one logarithm (the contact loop's hot path)."""
    zero = type(d)(0.0)
    if d >= dhat:
        return zero, zero
    if d >= dc:
        lg = wp.log(d / dhat)
        e = d - dhat
        return -e * e * lg, -e * (type(d)(2.0) * lg - dhat / d + type(d)(1.0))
    e = d - dc
    g = ipc_barrier_log_grad(dc, dhat)
    h = ipc_barrier_log_hess(dc, dhat)
    return ipc_barrier_log(dc, dhat) + g * e + type(d)(0.5) * h * e * e, g + h * e


@wp.func
def ipc_barrier_grad_hess(d: Any, dhat: Any, dc: Any):
    """(b(d), b'(d), b''(d)) sharing one logarithm (the contact adjoint's hot path)."""
    zero = type(d)(0.0)
    one = type(d)(1.0)
    two = type(d)(2.0)
    if d >= dhat:
        return zero, zero, zero
    if d >= dc:
        lg = wp.log(d / dhat)
        e = d - dhat
        q = two * lg - dhat / d + one
        return -e * e * lg, -e * q, -q - e * (two / d + dhat / (d * d))
    e = d - dc
    g = ipc_barrier_log_grad(dc, dhat)
    h = ipc_barrier_log_hess(dc, dhat)
    return ipc_barrier_log(dc, dhat) + g * e + type(d)(0.5) * h * e * e, g + h * e, h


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
