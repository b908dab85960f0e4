"""Per-sample contact sums over a robot's obstacles (circles and raster), paper Alg. 1 lines 4-10.

One loop over the obstacle list gives everything a sample needs: the alpha-weighted barrier
sum, its gradient, the soft-clearance terms and the friction direction (tangential velocity
weighted by the barrier pressure |alpha_k b'(d_jk)|).

The calling kernel stores the sums of sample (b, j) (packed in one 8-vector) into an array,
and the backward pass reads them there (``wp.func_replay``) instead of running the obstacle loop
once more before differentiating it: Warp's adjoint of a kernel first replays its forward code,
and for this loop that replay was a third of the backward's pair work. Custom replays need
concrete types and a single return value, so the function is built once per scalar type
(overloads merged) and returns the packed vector; :func:`unpack_contact_sums` opens it.
"""

from typing import Any

import warp as wp

from .bulk import soft_clearance_term_and_grad
from .distance import circle_distance, raster_distance
from .ipc_barrier import ipc_barrier_and_grad
from .types import BARRIER_DC, CONTACT_VEC, DHAT, SCALAR_TYPES, SOFT_DCAP, SOFT_DCLIP, SOFT_KAPPA, VEC2


def _contact_sums_for(T, V, S):
    @wp.func
    def contact_sums(
        x: V,
        v: V,
        b: int,
        j: int,
        model: wp.array(dtype=T),
        obs_center: wp.array2d(dtype=V),
        obs_radius: wp.array2d(dtype=T),
        obs_count: wp.array(dtype=wp.int32),
        alpha: wp.array2d(dtype=T),
        alpha_raster: wp.array(dtype=T),
        sdf: wp.array3d(dtype=T),
        raster_id: wp.array(dtype=wp.int32),
        raster_origin: wp.array(dtype=V),
        raster_res: wp.array(dtype=T),
        stored: wp.array2d(dtype=S),
    ):
        """(sum_k alpha_k b, sum_k alpha_k b' grad d, S_j, dS_j/dx, sum_k |alpha_k b'| v_t) packed in
        one vector; the caller stores it into ``stored[b, j]`` (the replay reads it there)."""
        dhat = model[DHAT]
        dc = model[BARRIER_DC] * dhat
        kappa = model[SOFT_KAPPA]
        dclip = model[SOFT_DCLIP]
        dcap = model[SOFT_DCAP]
        reach = wp.max(dhat, dcap)  # pairs beyond both contribute nothing
        energy = T(0.0)
        soft = T(0.0)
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
        return S(energy, grad[0], grad[1], soft, soft_grad[0], soft_grad[1], friction[0], friction[1])

    @wp.func_replay(contact_sums)
    def replay_contact_sums(
        x: V,
        v: V,
        b: int,
        j: int,
        model: wp.array(dtype=T),
        obs_center: wp.array2d(dtype=V),
        obs_radius: wp.array2d(dtype=T),
        obs_count: wp.array(dtype=wp.int32),
        alpha: wp.array2d(dtype=T),
        alpha_raster: wp.array(dtype=T),
        sdf: wp.array3d(dtype=T),
        raster_id: wp.array(dtype=wp.int32),
        raster_origin: wp.array(dtype=V),
        raster_res: wp.array(dtype=T),
        stored: wp.array2d(dtype=S),
    ):
        return stored[b, j]

    return contact_sums


contact_sums = _contact_sums_for(SCALAR_TYPES[0], VEC2[SCALAR_TYPES[0]], CONTACT_VEC[SCALAR_TYPES[0]])
for _scalar in SCALAR_TYPES[1:]:
    contact_sums.add_overload(_contact_sums_for(_scalar, VEC2[_scalar], CONTACT_VEC[_scalar]))


@wp.func
def unpack_contact_sums(s: Any):
    """(energy, barrier gradient, soft clearance S_j, dS_j/dx, friction) of a packed vector."""
    return s[0], wp.vector(s[1], s[2]), s[3], wp.vector(s[4], s[5]), wp.vector(s[6], s[7])
