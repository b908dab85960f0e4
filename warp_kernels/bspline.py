"""Periodic uniform cubic B-spline ring geometry (paper eqs. 33-36, plus shape offsets psi).

The ring boundary is S(u) = sum_i N_i3(u) P_i with world control points
P_i = o + s R(theta) (P0_i + psi_i)  (eq. 35 with the shape offsets psi as true DOFs).
Sample j sits at u_j = j / K; only four basis functions are non-zero there, so the basis
is stored as (K, 4) weight tables plus the index of the first control point.
"""

from typing import Any

import warp as wp

from . import types as t
from .types import overload_all


@wp.func
def cubic_bspline_weights(tau: Any):
    """The four uniform cubic B-spline weights on one knot span, tau in [0, 1)."""
    one = type(tau)(1.0)
    sixth = one / type(tau)(6.0)
    t2 = tau * tau
    t3 = t2 * tau
    w0 = (one - tau) * (one - tau) * (one - tau) * sixth
    w1 = (type(tau)(3.0) * t3 - type(tau)(6.0) * t2 + type(tau)(4.0)) * sixth
    w2 = (type(tau)(-3.0) * t3 + type(tau)(3.0) * t2 + type(tau)(3.0) * tau + one) * sixth
    w3 = t3 * sixth
    return w0, w1, w2, w3


@wp.func
def cubic_bspline_dweights(tau: Any):
    """d/dtau of :func:`cubic_bspline_weights`."""
    one = type(tau)(1.0)
    half = type(tau)(0.5)
    t2 = tau * tau
    d0 = -(one - tau) * (one - tau) * half
    d1 = type(tau)(1.5) * t2 - type(tau)(2.0) * tau
    d2 = type(tau)(-1.5) * t2 + tau + half
    d3 = t2 * half
    return d0, d1, d2, d3


@wp.func
def cubic_bspline_ddweights(tau: Any):
    """d^2/dtau^2 of :func:`cubic_bspline_weights`."""
    one = type(tau)(1.0)
    return one - tau, type(tau)(3.0) * tau - type(tau)(2.0), type(tau)(-3.0) * tau + one, tau


@wp.kernel
def bspline_basis_kernel(
    n_ctrl: wp.int32,
    n_samples: wp.int32,
    unit: Any,
    weights: wp.array2d(dtype=Any),
    dweights: wp.array2d(dtype=Any),
    ddweights: wp.array2d(dtype=Any),
    first: wp.array(dtype=wp.int32),
):
    """Basis tables B, dB/du, d2B/du2 (K x 4) and first control index per sample (eq. 36)."""
    j = wp.tid()
    t = unit * type(unit)(j) * type(unit)(n_ctrl) / type(unit)(n_samples)
    i0 = int(wp.floor(t))
    tau = t - type(unit)(i0)
    n = type(unit)(n_ctrl)
    w0, w1, w2, w3 = cubic_bspline_weights(tau)
    d0, d1, d2, d3 = cubic_bspline_dweights(tau)
    e0, e1, e2, e3 = cubic_bspline_ddweights(tau)
    weights[j, 0] = w0
    weights[j, 1] = w1
    weights[j, 2] = w2
    weights[j, 3] = w3
    dweights[j, 0] = d0 * n
    dweights[j, 1] = d1 * n
    dweights[j, 2] = d2 * n
    dweights[j, 3] = d3 * n
    ddweights[j, 0] = e0 * n * n
    ddweights[j, 1] = e1 * n * n
    ddweights[j, 2] = e2 * n * n
    ddweights[j, 3] = e3 * n * n
    first[j] = (i0 - 1 + n_ctrl) % n_ctrl


overload_all(bspline_basis_kernel, ("n_ctrl", "i"), ("n_samples", "i"), ("unit", "T"), ("weights", "a2T"),
             ("dweights", "a2T"), ("ddweights", "a2T"), ("first", "ai"))


@wp.func
def rotate(theta: Any, v: Any):
    """R(theta) v."""
    c = wp.cos(theta)
    s = wp.sin(theta)
    return wp.vector(c * v[0] - s * v[1], s * v[0] + c * v[1])


@wp.func
def rotate_cs(c: Any, s: Any, v: Any):
    """R v for R given by c = cos(theta), s = sin(theta) (a kernel computes them once)."""
    return wp.vector(c * v[0] - s * v[1], s * v[0] + c * v[1])


@wp.func
def rotate_cs_transpose(c: Any, s: Any, v: Any):
    """R^T v for c = cos(theta), s = sin(theta)."""
    return wp.vector(c * v[0] + s * v[1], -s * v[0] + c * v[1])


@wp.func
def wrap_index(i: int, n: int):
    """i mod n for 0 <= i < 2n (a compare instead of an integer division)."""
    if i >= n:
        return i - n
    return i


@wp.func
def perp(v: Any):
    """J v with J = [[0, -1], [1, 0]] (eq. 44)."""
    return wp.vector(-v[1], v[0])


@wp.func
def cross2(a: Any, b: Any):
    return a[0] * b[1] - a[1] * b[0]


@wp.func
def body_curve(geom: Any, psi: wp.array2d(dtype=Any), b: int, j: int):
    """Body-frame curve A_j = sum_i B_ji (P0_i + psi_i) and its first two u-derivatives."""
    n = geom.rest.shape[0]
    a = geom.rest[0] - geom.rest[0]  # zero vector of the right type
    a1 = a
    a2 = a
    for m in range(4):
        i = wrap_index(geom.first[j] + m, n)
        p = geom.rest[i] + psi[b, i]
        a += p * geom.weights[j, m]
        a1 += p * geom.dweights[j, m]
        a2 += p * geom.ddweights[j, m]
    return a, a1, a2


@wp.func
def body_point(geom: Any, psi: wp.array2d(dtype=Any), b: int, j: int):
    """Body-frame curve point A_j alone (what the shoelace neighbours need)."""
    n = geom.rest.shape[0]
    a = geom.rest[0] - geom.rest[0]
    for m in range(4):
        i = wrap_index(geom.first[j] + m, n)
        a += (geom.rest[i] + psi[b, i]) * geom.weights[j, m]
    return a


@wp.kernel
def ring_geometry_kernel(geom: Any, q: Any, points: wp.array2d(dtype=Any), tangents: wp.array2d(dtype=Any)):
    """World samples X_j = o + s R A_j and tangents X'_j = s R A'_j (eq. 36), shape (B, K)."""
    b, j = wp.tid()
    a, a1, a2 = body_curve(geom, q.psi, b, j)
    points[b, j] = q.center[b] + rotate(q.theta[b], a) * q.scale[b]
    tangents[b, j] = rotate(q.theta[b], a1) * q.scale[b]


overload_all(ring_geometry_kernel, ("geom", t.GEOMETRY), ("q", t.COORDS), ("points", "a2V"), ("tangents", "a2V"))
