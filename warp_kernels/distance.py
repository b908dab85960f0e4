"""Distances from ring samples to the world: circles (analytic) and a raster SDF (bilinear).

Algorithm 1 line 4: d_jk = ||X_j - c_k|| - r_k. Raster convention: ``sdf[r, iy, ix]`` is the
signed distance at the centre of cell (ix, iy), which lies at
``origin + ((ix + 0.5) res, (iy + 0.5) res)``; row 0 is the bottom (smallest y).
"""

from typing import Any

import warp as wp

from .bspline import body_point, rotate_cs
from . import types as t
from .types import overload_all


@wp.func
def circle_distance(x: Any, c: Any, r: Any):
    """Signed distance from point x to the circle (c, r) and its unit gradient (one square root)."""
    diff = x - c
    length = wp.length(diff)
    if length > type(r)(0.0):
        return length - r, diff / length
    return -r, diff  # at the centre: zero gradient, as wp.normalize gives


@wp.func
def raster_distance(sdf: wp.array3d(dtype=Any), rid: int, origin: Any, res: Any, x: Any):
    """Bilinearly interpolated SDF of raster ``rid`` at x, and its gradient.

    Outside the raster the sample coordinates are clamped to the border cells, so the
    distance is constant there and its gradient in the clamped direction is zero.
    """
    h = sdf.shape[1]
    w = sdf.shape[2]
    zero = type(res)(0.0)
    one = type(res)(1.0)
    gx = (x[0] - origin[0]) / res - type(res)(0.5)
    gy = (x[1] - origin[1]) / res - type(res)(0.5)
    sx = one / res
    sy = one / res
    xmax = type(res)(w - 1)
    ymax = type(res)(h - 1)
    if gx < zero or gx > xmax:
        sx = zero
    if gy < zero or gy > ymax:
        sy = zero
    gx = wp.clamp(gx, zero, xmax)
    gy = wp.clamp(gy, zero, ymax)
    ix = wp.min(int(wp.floor(gx)), wp.max(w - 2, 0))
    iy = wp.min(int(wp.floor(gy)), wp.max(h - 2, 0))
    ix1 = wp.min(ix + 1, w - 1)
    iy1 = wp.min(iy + 1, h - 1)
    fx = gx - type(res)(ix)
    fy = gy - type(res)(iy)
    v00 = sdf[rid, iy, ix]
    v10 = sdf[rid, iy, ix1]
    v01 = sdf[rid, iy1, ix]
    v11 = sdf[rid, iy1, ix1]
    d = (one - fx) * (one - fy) * v00 + fx * (one - fy) * v10 + (one - fx) * fy * v01 + fx * fy * v11
    ddx = ((one - fy) * (v10 - v00) + fy * (v11 - v01)) * sx
    ddy = ((one - fx) * (v01 - v00) + fx * (v11 - v10)) * sy
    return d, wp.vector(ddx, ddy)


@wp.kernel
def raster_distance_kernel(
    sdf: wp.array3d(dtype=Any),
    rid: wp.int32,
    origin: Any,
    res: Any,
    points: wp.array(dtype=Any),
    dist: wp.array(dtype=Any),
    grad: wp.array(dtype=Any),
):
    """Bilinear SDF and gradient at arbitrary points (for the numpy API and tests)."""
    i = wp.tid()
    d, g = raster_distance(sdf, rid, origin, res, points[i])
    dist[i] = d
    grad[i] = g


overload_all(raster_distance_kernel, ("sdf", "a3T"), ("rid", "i"), ("origin", "V"), ("res", "T"), ("points", "aV"),
             ("dist", "aT"), ("grad", "aV"))


@wp.kernel
def min_clearance_kernel(geom: Any, q: Any, world: Any, cap: Any, clearance: wp.array(dtype=Any)):
    """min_{j,k} d_jk per robot (Algorithm 1 line 4), capped at ``cap``. Not differentiated.

    A circle whose squared centre distance is at least (best + r)^2 cannot lower the running
    minimum ``best``, so its square root is skipped (with a relative margin far above float
    rounding, the minimum is that of every pair, to within an ulp)."""
    b = wp.tid()
    best = cap
    c = wp.cos(q.theta[b])
    sn = wp.sin(q.theta[b])
    rid = world.raster_id[b]
    margin = type(cap)(1.0001)
    for j in range(geom.weights.shape[0]):
        a = body_point(geom, q.psi, b, j)
        x = q.center[b] + rotate_cs(c, sn, a) * q.scale[b]
        if rid >= 0:
            dr, gr = raster_distance(world.sdf, rid, world.raster_origin[rid], world.raster_res[rid], x)
            best = wp.min(best, dr)
        for k in range(world.obs_count[b]):
            lim = best + world.obs_radius[b, k]
            if lim > type(cap)(0.0):
                diff = x - world.obs_center[b, k]
                if wp.dot(diff, diff) < lim * lim * margin:
                    d, nrm = circle_distance(x, world.obs_center[b, k], world.obs_radius[b, k])
                    best = wp.min(best, d)
    clearance[b] = best


overload_all(min_clearance_kernel, ("geom", t.GEOMETRY), ("q", t.COORDS), ("world", t.WORLD), ("cap", "T"),
             ("clearance", "aT"))
