"""Conservative advancement: the fraction of a symplectic Euler step that cannot cross a sensed surface.

IPC keeps its promise (no intersection, ever) by filtering every step with a continuous-collision
bound (Li et al. 2020, the CCD-filtered line search); a fixed-step symplectic Euler update
(eqs. 68-69) has none, so with the barrier's finite continuation below d_c a hard enough push
steps over it. This kernel bounds each step instead. For robot b it takes the step
q -> q + dq that :mod:`warp_kernels.integrator` would make, and finds the largest fraction
eta in {1, 1/2, 1/4, ..., 2^-MAX_HALVINGS} (else 0: the robot holds still for that step) such that
every ring sample j that starts outside the sensed world (the robot's circles and raster, as the
navigator's sensed clearance measures them; distance d0_j > 0) provably keeps

    d_j(path) >= d0_j - allowance(d0_j),
    allowance(d) = (1 - KEEP) max(d - FLOOR, 0) + CREEP min(d, FLOOR),

so it comes at most 90 % of the way towards the sensed world above 1 mm and creeps by at most
0.1 % of its distance per step within 1 mm. The proof per sample: along q + t eta dq, t in [0, 1],
its speed is at most eta delta_j with

    delta_j = |do| + (|ds| + s_hi |dtheta|) max(|A_j|, |A_j'|) + s_hi |dA_j|

(X_j = o + s R(theta) A_j, A_j the body-frame point; s_hi the larger scale), so its path is at most
eta delta_j long, and a distance with Lipschitz constant L cannot fall below
(d_start + d_end - L length) / 2 along a path of that length (L = 1 for a circle, sqrt(2) for the
bilinear raster SDF, whose partial derivatives are each at most 1 for a distance grid), surface by
surface. The bound counts every motion, towards a surface or along it: a sample d from a surface
may slide along it by about 2 allowance(d) / L per step (about 16 mm at d = 1 cm, so the ring
slides freely there, but within a few millimetres sliding is slowed, within 1 mm nearly stopped;
a sharper bound, e.g. the path's distance to its chord for circles, is future work). Far from
every surface (the common case) a first cheap test accepts eta = 1: the step is then plain
symplectic Euler, bit for bit.

A sample that starts inside a sensed estimate (d0_j <= 0: a map update put the estimate on the
ring, counted as a sensed overlap) may end no deeper than it started, and is free to leave. The
fraction is data for the adjoint (no backward: the integrator reads it as a constant, as IPC's line
search treats its step size), so gradients are those of the step with eta held fixed.
``start_gap`` is the smallest d0_j of the robot (the step's sensed clearance before it moves).

Float rounding: the kernel certifies its own end positions, which the integrator and the clearance
query recompute to within a few ulp (about 1e-6 m at 10 m in float32); within the 1 mm floor the
creep of 0.1 % per step takes thousands of steps of continuous pushing to come that close.
"""

from typing import Any

import warp as wp

from .bspline import body_point, rotate_cs, wrap_index
from .distance import circle_distance, raster_distance
from .integrator import euler_rigid, euler_shape_momentum
from . import types as t
from .types import overload_all

KEEP = 0.1            # a sample keeps at least this fraction of its distance above the floor per step
FLOOR = 1e-3          # m: within this distance of a sensed surface a sample creeps ...
CREEP = 1e-3          # ... at most this fraction of its distance per step
RASTER_LIPSCHITZ = 1.4142135623730951   # |grad| bound of a bilinear interpolant of a distance grid
MAX_HALVINGS = 12     # eta = 2^-12 is the smallest fraction tried before the step is held (eta = 0)


@wp.func
def advance_allowance(d: Any):
    """How much closer than d (> 0) a sample may come in one step (see the module docstring)."""
    zero = d - d
    floor = type(d)(FLOOR)
    return type(d)(1.0 - KEEP) * wp.max(d - floor, zero) + type(d)(CREEP) * wp.min(wp.max(d, zero), floor)


@wp.func
def sample_kept(d0: Any, d1: Any, bound: Any):
    """Whether a sample is kept: from outside the sensed world (d0 > 0), the lower bound along its
    path stays within the allowance; from inside a sensed estimate (d0 <= 0: a map update put it on
    the ring), its end is no deeper than its start, and it is free to leave."""
    if d0 <= d0 - d0:
        return d1 >= d0
    return bound >= d0 - advance_allowance(d0)


@wp.func
def step_shape_point(geom: Any, model: Any, q: Any, p: Any, f: Any, b: int, j: int, frac: Any):
    """Body-frame point A_j of the shape q.psi + frac dpsi, with dpsi the step's shape update."""
    n = geom.rest.shape[0]
    a = geom.rest[0] - geom.rest[0]
    for m in range(4):
        i = wrap_index(geom.first[j] + m, n)
        pp = euler_shape_momentum(model, p, f, b, i)
        a += (geom.rest[i] + q.psi[b, i] + pp * (model.dt / model.mass_shape) * frac) * geom.weights[j, m]
    return a


@wp.func
def sample_bound(geom: Any, model: Any, q: Any, p: Any, f: Any, b: int, j: int, do: Any, dth: Any, ds: Any,
                 s_hi: Any):
    """(A_j at the start, delta_j): the body point and the bound on the sample's speed |dX/dt| along
    q + t dq, t in [0, 1] (so on its path length)."""
    a0 = body_point(geom, q.psi, b, j)
    a1 = step_shape_point(geom, model, q, p, f, b, j, ds - ds + type(ds)(1.0))
    reach = wp.max(wp.length(a0), wp.length(a1))
    delta = wp.length(do) + (wp.abs(ds) + s_hi * wp.abs(dth)) * reach + s_hi * wp.length(a1 - a0)
    return a0, delta


@wp.func
def sensed_distance(x: Any, b: int, world: Any):
    """Distance of point x to robot b's sensed world (circles and raster), as min_clearance sees it."""
    best = world.raster_res[0] - world.raster_res[0] + type(world.raster_res[0])(1.0e30)
    rid = world.raster_id[b]
    if rid >= 0:
        dr, gr = raster_distance(world.sdf, rid, world.raster_origin[rid], world.raster_res[rid], x)
        best = dr
    for k in range(world.obs_count[b]):
        d, nrm = circle_distance(x, world.obs_center[b, k], world.obs_radius[b, k])
        best = wp.min(best, d)
    return best


@wp.func
def path_keeps_distance(x0: Any, x1: Any, length: Any, b: int, world: Any):
    """(d0, d1, the lower bound on the distance along a path of that length from x0 to x1) to the
    sensed world, the bound taken surface by surface with each one's Lipschitz constant."""
    big = length - length + type(length)(1.0e30)
    d0 = big
    d1 = big
    bound = big
    rid = world.raster_id[b]
    if rid >= 0:
        r0, g0 = raster_distance(world.sdf, rid, world.raster_origin[rid], world.raster_res[rid], x0)
        r1, g1 = raster_distance(world.sdf, rid, world.raster_origin[rid], world.raster_res[rid], x1)
        d0 = r0
        d1 = r1
        bound = type(length)(0.5) * (r0 + r1 - type(length)(RASTER_LIPSCHITZ) * length)
    for k in range(world.obs_count[b]):
        c0, n0 = circle_distance(x0, world.obs_center[b, k], world.obs_radius[b, k])
        c1, n1 = circle_distance(x1, world.obs_center[b, k], world.obs_radius[b, k])
        d0 = wp.min(d0, c0)
        d1 = wp.min(d1, c1)
        bound = wp.min(bound, type(length)(0.5) * (c0 + c1 - length))
    return d0, d1, bound


@wp.kernel(enable_backward=False)
def step_fraction_kernel(model: Any, geom: Any, q: Any, p: Any, f: Any, ctl: Any, impulse: wp.array(dtype=Any),
                         world: Any, eta: wp.array(dtype=Any), start_gap: wp.array(dtype=Any)):
    """eta[b]: the largest safe fraction of robot b's step; start_gap[b]: its sensed clearance
    before the step. An inactive robot, or a model with ``safe_step`` 0, gets eta = 1."""
    b = wp.tid()
    one = model.dt - model.dt + type(model.dt)(1.0)
    zero = one - one
    n_samples = geom.weights.shape[0]
    po, pth, ps, o_new, th_new, s_new = euler_rigid(model, q, p, f, ctl, impulse, b)
    do = o_new - q.center[b]
    dth = th_new - q.theta[b]
    ds = s_new - q.scale[b]
    s0 = q.scale[b]
    s_hi = wp.max(s0, s_new)
    c0 = wp.cos(q.theta[b])
    sn0 = wp.sin(q.theta[b])
    # first pass: the start gap, and whether every sample is far enough for the whole step
    gap = one * type(model.dt)(1.0e30)
    free = int(1)
    for j in range(n_samples):
        a0, delta = sample_bound(geom, model, q, p, f, b, j, do, dth, ds, s_hi)
        x0 = q.center[b] + rotate_cs(c0, sn0, a0) * s0
        d0 = sensed_distance(x0, b, world)
        gap = wp.min(gap, d0)
        if type(model.dt)(RASTER_LIPSCHITZ) * delta > advance_allowance(d0):
            free = 0
    start_gap[b] = gap
    frac = one
    if free == 0 and ctl.active[b] != 0 and model.safe_step > zero:
        frac = zero
        trial = float(one)
        tries = int(0)
        while tries <= MAX_HALVINGS:
            tr = type(model.dt)(trial)
            c1 = wp.cos(q.theta[b] + dth * tr)
            sn1 = wp.sin(q.theta[b] + dth * tr)
            o1 = q.center[b] + do * tr
            s1 = s0 + ds * tr
            ok = int(1)
            j = int(0)
            while j < n_samples and ok == 1:
                a0, delta = sample_bound(geom, model, q, p, f, b, j, do, dth, ds, s_hi)
                x0 = q.center[b] + rotate_cs(c0, sn0, a0) * s0
                x1 = o1 + rotate_cs(c1, sn1, step_shape_point(geom, model, q, p, f, b, j, tr)) * s1
                d0, d1, bound = path_keeps_distance(x0, x1, delta * tr, b, world)
                if not sample_kept(d0, d1, bound):
                    ok = 0
                j += 1
            if ok == 1:
                frac = tr
                tries = MAX_HALVINGS + 1
            else:
                trial = trial * 0.5
                tries += 1
    eta[b] = frac


overload_all(step_fraction_kernel, ("model", t.MODEL), ("geom", t.GEOMETRY), ("q", t.COORDS), ("p", t.COORDS),
             ("f", t.COORDS), ("ctl", t.CONTROLS), ("impulse", "aV"), ("world", t.WORLD), ("eta", "aT"),
             ("start_gap", "aT"))
