"""Scalar losses of a rollout state, accumulated into ``loss[0]`` (for gradient checks and training)."""

from typing import Any

import warp as wp

from . import types as t
from .types import overload_all


@wp.kernel
def state_tracking_loss_kernel(
    center: wp.array(dtype=Any),
    theta: wp.array(dtype=Any),
    scale: wp.array(dtype=Any),
    psi: wp.array2d(dtype=Any),
    p_center: wp.array(dtype=Any),
    ref_center: wp.array(dtype=Any),
    weight: Any,
    loss: wp.array(dtype=Any),
):
    """loss += w (||o - o_ref||^2 + theta^2 + (s - 1)^2 + ||p_o||^2 + sum_i ||psi_i||^2)."""
    b = wp.tid()
    one = type(weight)(1.0)
    d = center[b] - ref_center[b]
    e = wp.dot(d, d) + theta[b] * theta[b] + (scale[b] - one) * (scale[b] - one) + wp.dot(p_center[b], p_center[b])
    for i in range(psi.shape[1]):
        e += wp.dot(psi[b, i], psi[b, i])
    wp.atomic_add(loss, 0, weight * e)


overload_all(state_tracking_loss_kernel, t.CONFIG, ("p_center", "aV"), ("ref_center", "aV"), ("weight", "T"), ("loss", "aT"))
