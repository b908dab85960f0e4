"""Scalar losses of a rollout state, accumulated into ``loss[0]`` (for gradient checks and training)."""

from typing import Any

import warp as wp

from . import types as t
from .types import overload_all


@wp.kernel
def state_tracking_loss_kernel(q: Any, p: Any, ref_center: wp.array(dtype=Any), weight: Any, loss: wp.array(dtype=Any)):
    """loss += w (||o - o_ref||^2 + theta^2 + (s - 1)^2 + ||p_o||^2 + sum_i ||psi_i||^2)."""
    b = wp.tid()
    one = type(weight)(1.0)
    d = q.center[b] - ref_center[b]
    e = (wp.dot(d, d) + q.theta[b] * q.theta[b] + (q.scale[b] - one) * (q.scale[b] - one)
         + wp.dot(p.center[b], p.center[b]))
    for i in range(q.psi.shape[1]):
        e += wp.dot(q.psi[b, i], q.psi[b, i])
    wp.atomic_add(loss, 0, weight * e)


overload_all(state_tracking_loss_kernel, ("q", t.COORDS), ("p", t.COORDS), ("ref_center", "aV"), ("weight", "T"),
             ("loss", "aT"))
