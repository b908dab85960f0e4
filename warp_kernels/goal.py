"""Goal attraction E_goal (paper eqs. 45, 62) with a Huber tail.

E_goal = ||e||^2                          for ||e|| <= delta
E_goal = 2 delta ||e|| - delta^2          beyond (C1; the force saturates at 2 beta delta)
with e = c - x_g. The paper's pure quadratic (delta <= 0) pulls with 2 beta ||e||, ~10 N at a
2.5 m stage exit, far faster than a window sensed every T_y steps can keep up with.
"""

from typing import Any

import warp as wp

from . import types as t
from .types import overload_all


@wp.func
def goal_energy(e: Any, delta: Any):
    r = wp.length(e)
    if delta <= type(delta)(0.0) or r <= delta:
        return wp.dot(e, e)
    return type(delta)(2.0) * delta * r - delta * delta


@wp.func
def goal_energy_grad(e: Any, delta: Any):
    """dE_goal/de."""
    r = wp.length(e)
    if delta <= type(delta)(0.0) or r <= delta:
        return e * type(delta)(2.0)
    return e * (type(delta)(2.0) * delta / r)


@wp.kernel
def goal_force_kernel(model: Any, q: Any, ctl: Any, f_goal: wp.array(dtype=Any)):
    """The centre form's goal force -beta dE_goal/dc (eq. 45 with the Huber tail), the very term the
    generalized force adds, for the navigator's step log."""
    b = wp.tid()
    f_goal[b] = -goal_energy_grad(q.center[b] - ctl.goal[b], model.goal_huber) * ctl.beta[b]


overload_all(goal_force_kernel, ("model", t.MODEL), ("q", t.COORDS), ("ctl", t.CONTROLS), ("f_goal", "aV"))
