"""Per-sample contact sums over a robot's obstacles (circles and raster), paper Alg. 1 lines 4-10.

One loop over the obstacle list gives everything a sample needs: the alpha-weighted barrier
sum, its gradient, the soft-clearance terms and the friction direction (tangential velocity
weighted by the barrier pressure |alpha_k b'(d_jk)|).
"""

from typing import Any

import warp as wp

from .bulk import soft_clearance_term_and_grad
from .distance import circle_distance, raster_distance
from .ipc_barrier import ipc_barrier_and_grad
from .types import BARRIER_DC, DHAT, SOFT_DCAP, SOFT_DCLIP, SOFT_KAPPA


@wp.func
def contact_sums(
    x: Any,
    v: Any,
    b: int,
    model: wp.array(dtype=Any),
    obs_center: wp.array2d(dtype=Any),
    obs_radius: wp.array2d(dtype=Any),
    obs_count: wp.array(dtype=wp.int32),
    alpha: wp.array2d(dtype=Any),
    alpha_raster: wp.array(dtype=Any),
    sdf: wp.array3d(dtype=Any),
    raster_id: wp.array(dtype=wp.int32),
    raster_origin: wp.array(dtype=Any),
    raster_res: wp.array(dtype=Any),
):
    """Returns (sum_k alpha_k b, sum_k alpha_k b' grad d, S_j, dS_j/dx, sum_k |alpha_k b'| v_t)."""
    dhat = model[DHAT]
    dc = model[BARRIER_DC] * dhat
    kappa = model[SOFT_KAPPA]
    dclip = model[SOFT_DCLIP]
    dcap = model[SOFT_DCAP]
    reach = wp.max(dhat, dcap)  # pairs beyond both contribute nothing
    zero = dhat - dhat
    energy = zero
    soft = zero
    grad = x - x
    soft_grad = x - x
    friction = x - x
    for k in range(obs_count[b]):
        diff = x - obs_center[b, k]
        lim = obs_radius[b, k] + reach
        if wp.dot(diff, diff) < lim * lim:  # skip far pairs before the square root
            d, nrm = circle_distance(x, obs_center[b, k], obs_radius[b, k])
            if d < dhat:
                bv, bg = ipc_barrier_and_grad(d, dhat, dc)
                db = alpha[b, k] * bg
                energy += alpha[b, k] * bv
                grad += nrm * db
                friction += (v - nrm * wp.dot(v, nrm)) * wp.abs(db)
            if d < dcap:
                sv, sg = soft_clearance_term_and_grad(d, kappa, dclip, dcap)
                soft += sv
                soft_grad += nrm * sg
    rid = raster_id[b]
    if rid >= 0:
        dr, gr = raster_distance(sdf, rid, raster_origin[rid], raster_res[rid], x)
        bv, bg = ipc_barrier_and_grad(dr, dhat, dc)
        sv, sg = soft_clearance_term_and_grad(dr, kappa, dclip, dcap)
        dbr = alpha_raster[b] * bg
        energy += alpha_raster[b] * bv
        grad += gr * dbr
        soft += sv
        soft_grad += gr * sg
        nr = wp.normalize(gr)
        friction += (v - nr * wp.dot(v, nr)) * wp.abs(dbr)
    return energy, grad, soft, soft_grad, friction
