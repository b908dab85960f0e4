"""Sensor-policy energy (paper D.1, eqs. 49-52) and its short gradient flow.

Sensor state y = (h, a): window margin h (the window's half-size is the ring extent plus h)
and look-ahead a along the heading u, so the window centre is c_y = c + a u. The energy

  E_y = S_h h^2 + S_a a^2                                    (E_sensor = ||y||_S^2)
      + alpha_b sum_i exp(-||x_i - c_y||^2 / 2 sigma_b^2)    (barrier potential, eq. 49)
      - alpha_f sum_j exp(-||f_j - c_y||^2 / 2 sigma_f^2)    (free-space potential, eq. 50)
      - alpha_d log(1 + n(h) / N)                            (density potential, eq. 51)

with x_i the known obstacle centres, f_j known-free points ahead (the stage path), and the soft
count n(h) = sum_i exp(-||x_i - c_y||^2 / 2 (extent + h)^2). A larger window costs energy; it
pays off only where known clutter is dense. ``sensor_flow_kernel`` takes ``n_iter`` projected
gradient steps per sensor query and records the trajectory y_{0:T} and scores dE/dy (eq. 52).
"""

from typing import Any

import warp as wp

from .types import declare_struct, overload_all

SENSOR_FIELDS = ("s_h", "s_a", "alpha_b", "sigma_b", "alpha_f", "sigma_f", "alpha_d", "step",
                 "h_min", "h_max", "a_min", "a_max")
SENSOR_PARAMS = declare_struct("SensorParams", tuple((n, "T") for n in SENSOR_FIELDS),
                               "The weights of E_y, the flow's step and the box of y = (h, a).")


@wp.func
def sensor_energy_grad(
    prm: Any,
    c: Any,
    u: Any,
    extent: Any,
    h: Any,
    a: Any,
    b: int,
    obs: wp.array2d(dtype=Any),
    n_obs: int,
    free: wp.array2d(dtype=Any),
    n_free: int,
):
    """(E_y, dE/dh, dE/da) at y = (h, a)."""
    one = type(h)(1.0)
    two = type(h)(2.0)
    cy = c + u * a
    e = prm.s_h * h * h + prm.s_a * a * a
    gh = two * prm.s_h * h
    ga = two * prm.s_a * a
    hb = two * prm.sigma_b * prm.sigma_b
    he = extent + h
    count = h - h
    dcount_h = h - h
    dcount_a = h - h
    for i in range(n_obs):
        r = obs[b, i] - cy
        r2 = wp.dot(r, r)
        eb = prm.alpha_b * wp.exp(-r2 / hb)
        e += eb
        ga += eb * two * wp.dot(r, u) / hb
        en = wp.exp(-r2 / (two * he * he))
        count += en
        dcount_h += en * r2 / (he * he * he)
        dcount_a += en * wp.dot(r, u) / (he * he)
    hf = two * prm.sigma_f * prm.sigma_f
    for j in range(n_free):
        r = free[b, j] - cy
        ef = prm.alpha_f * wp.exp(-wp.dot(r, r) / hf)
        e -= ef
        ga -= ef * two * wp.dot(r, u) / hf
    total = type(h)(wp.max(n_obs, 1))
    e -= prm.alpha_d * wp.log(one + count / total)
    scale = prm.alpha_d / ((one + count / total) * total)
    gh -= scale * dcount_h
    ga -= scale * dcount_a
    return e, gh, ga


@wp.kernel
def sensor_flow_kernel(
    prm: Any,
    center: wp.array(dtype=Any),
    heading: wp.array(dtype=Any),
    extent: wp.array(dtype=Any),
    obs: wp.array2d(dtype=Any),
    obs_count: wp.array(dtype=wp.int32),
    free: wp.array2d(dtype=Any),
    free_count: wp.array(dtype=wp.int32),
    n_iter: wp.int32,
    y: wp.array2d(dtype=Any),
    y_traj: wp.array3d(dtype=Any),
    scores: wp.array3d(dtype=Any),
    energy: wp.array2d(dtype=Any),
):
    """Projected gradient flow y <- clip(y - step dE/dy) for ``n_iter`` steps; y is (B, 2) = (h, a)."""
    b = wp.tid()
    h = y[b, 0]
    a = y[b, 1]
    for k in range(n_iter + 1):
        e, gh, ga = sensor_energy_grad(prm, center[b], heading[b], extent[b], h, a, b, obs, obs_count[b],
                                       free, free_count[b])
        y_traj[b, k, 0] = h
        y_traj[b, k, 1] = a
        scores[b, k, 0] = gh
        scores[b, k, 1] = ga
        energy[b, k] = e
        h = wp.clamp(h - prm.step * gh, prm.h_min, prm.h_max)
        a = wp.clamp(a - prm.step * ga, prm.a_min, prm.a_max)
    y[b, 0] = y_traj[b, n_iter, 0]
    y[b, 1] = y_traj[b, n_iter, 1]


overload_all(sensor_flow_kernel, ("prm", SENSOR_PARAMS), ("center", "aV"), ("heading", "aV"), ("extent", "aT"),
             ("obs", "a2V"), ("obs_count", "ai"), ("free", "a2V"), ("free_count", "ai"), ("n_iter", "i"), ("y", "a2T"),
             ("y_traj", "a3T"), ("scores", "a3T"), ("energy", "a2T"))
