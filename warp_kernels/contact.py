"""Per-sample contact sums over a robot's obstacles (circles and raster), paper Alg. 1 lines 4-10.

One loop over the obstacle list gives everything a sample needs: the alpha-weighted barrier
sum, its gradient, the soft-clearance terms and the friction direction (tangential velocity
weighted by the barrier pressure |alpha_k b'(d_jk)|).

The circle loop has a hand-written adjoint (``wp.func_grad``; the gradient checks compare it
with finite differences) and a replay that reads the sums the forward pass stored
(``wp.func_replay``). Warp's own adjoint of the loop ran it three times (the kernel's forward
replay, then every pair replayed again before its adjoint); this one runs it once. Both need
concrete types and a single return value, so the function is built once per scalar type
(overloads merged) and returns the five sums packed in one 8-vector (:func:`unpack_contact_sums`).
Gradients flow to the sample position and velocity and to alpha; the obstacles' geometry (the
``World`` struct) is data (no gradient). alpha comes as its own array, not as a struct field:
inside a ``wp.func_grad`` the adjoint of a struct's array field is empty. The raster term has no
loop and keeps Warp's automatic adjoint.

:func:`sample_contact` is what the kernels call (the force pass and the energy sums): the circles'
sums, stored for the replay, plus the raster's share. Its own replay reads the stored sums too, so a
backward still runs the pair loop once. :func:`~warp_kernels.ipc_barrier.barrier_active` is the
barrier's gate d < d_hat.
"""

from typing import Any

import warp as wp

from .bulk import soft_clearance_term_and_grad, soft_clearance_term_grad_hess
from .distance import circle_distance, raster_distance
from .ipc_barrier import barrier_active, ipc_barrier_and_grad, ipc_barrier_grad_hess
from .types import CONTACT_VEC, CONTROLS, MODEL, SCALAR_TYPES, STRUCTS, VEC2, WORLD


@wp.func
def contact_constants(model: Any):
    """d_hat, d_c, kappa, d_clip, d_cap and the reach max(d_hat, d_cap) beyond which a pair
    contributes nothing."""
    dhat = model.dhat
    dcap = model.soft_dcap
    return dhat, model.barrier_dc * dhat, model.soft_kappa, model.soft_dclip, dcap, wp.max(dhat, dcap)


def _contact_sums_for(T, V, S, W, C):
    @wp.func
    def contact_sums(x: V, v: V, b: int, j: int, model: C, world: W, alpha: wp.array2d(dtype=T),
                     stored: wp.array2d(dtype=S)):
        """(sum_k alpha_k b, sum_k alpha_k b' grad d, S_j, dS_j/dx, sum_k |alpha_k b'| v_t) over the
        circles, packed in one vector; the caller stores it into ``stored[b, j]``."""
        dhat, dc, kappa, dclip, dcap, reach = contact_constants(model)
        energy = T(0.0)
        soft = T(0.0)
        grad = x - x
        soft_grad = x - x
        friction = x - x
        for k in range(world.obs_count[b]):
            diff = x - world.obs_center[b, k]
            lim = world.obs_radius[b, k] + reach
            if wp.dot(diff, diff) < lim * lim:  # skip far pairs before the square root
                d, nrm = circle_distance(x, world.obs_center[b, k], world.obs_radius[b, k])
                if barrier_active(d, dhat):
                    bv, bg = ipc_barrier_and_grad(d, dhat, dc)
                    db = alpha[b, k] * bg
                    energy += alpha[b, k] * bv
                    grad += nrm * db
                    friction += (v - nrm * wp.dot(v, nrm)) * wp.abs(db)
                if d < dcap:
                    sv, sg = soft_clearance_term_and_grad(d, kappa, dclip, dcap)
                    soft += sv
                    soft_grad += nrm * sg
        return S(energy, grad[0], grad[1], soft, soft_grad[0], soft_grad[1], friction[0], friction[1])

    @wp.func_replay(contact_sums)
    def replay_contact_sums(x: V, v: V, b: int, j: int, model: C, world: W, alpha: wp.array2d(dtype=T),
                            stored: wp.array2d(dtype=S)):
        return stored[b, j]

    @wp.func_grad(contact_sums)
    def adj_contact_sums(x: V, v: V, b: int, j: int, model: C, world: W, alpha: wp.array2d(dtype=T),
                         stored: wp.array2d(dtype=S), adj_ret: S):
        """Per pair, with n = (x - c)/rho, d = rho - r, db = alpha b'(d) and P = I - n n^T:
        d/dd collects alpha b' aE + alpha b'' (aG.n) + sgn(db) alpha b'' (aF.v_t) + S' aS + S'' (aSG.n),
        d/dn collects db aG - |db| ((v.n) aF + (aF.n) v) + S' aSG, and x gets n d/dd + P d/dn / rho;
        v gets |db| P aF; alpha_k gets b aE + b' (aG.n) + sgn(db) b' (aF.v_t)."""
        dhat, dc, kappa, dclip, dcap, reach = contact_constants(model)
        zero = T(0.0)
        a_energy = adj_ret[0]
        a_grad = V(adj_ret[1], adj_ret[2])
        a_soft = adj_ret[3]
        a_soft_grad = V(adj_ret[4], adj_ret[5])
        a_friction = V(adj_ret[6], adj_ret[7])
        gx = x - x
        gv = x - x
        alpha_grad = wp.adjoint[alpha]
        has_alpha_grad = alpha_grad.shape[0] > 0
        for k in range(world.obs_count[b]):
            diff = x - world.obs_center[b, k]
            lim = world.obs_radius[b, k] + reach
            if wp.dot(diff, diff) < lim * lim:
                rho = wp.length(diff)
                d = -world.obs_radius[b, k]
                nrm = diff
                if rho > zero:
                    d = rho - world.obs_radius[b, k]
                    nrm = diff / rho
                a_d = zero
                a_n = x - x
                if barrier_active(d, dhat):
                    bv, bg, bh = ipc_barrier_grad_hess(d, dhat, dc)
                    al = alpha[b, k]
                    db = al * bg
                    vn = wp.dot(v, nrm)
                    vt = v - nrm * vn
                    sgn = zero
                    if db > zero:
                        sgn = T(1.0)
                    if db < zero:
                        sgn = T(-1.0)
                    a_gn = wp.dot(a_grad, nrm)
                    a_fvt = wp.dot(a_friction, vt)
                    a_d += al * (bg * a_energy + bh * a_gn + sgn * bh * a_fvt)
                    a_n += a_grad * db - (a_friction * vn + v * wp.dot(a_friction, nrm)) * wp.abs(db)
                    gv += (a_friction - nrm * wp.dot(a_friction, nrm)) * wp.abs(db)
                    if has_alpha_grad:
                        wp.atomic_add(alpha_grad, b, k, bv * a_energy + bg * a_gn + sgn * bg * a_fvt)
                if d < dcap:
                    sv, sg, sh = soft_clearance_term_grad_hess(d, kappa, dclip, dcap)
                    a_d += sg * a_soft + sh * wp.dot(a_soft_grad, nrm)
                    a_n += a_soft_grad * sg
                if rho > zero:
                    gx += nrm * a_d + (a_n - nrm * wp.dot(a_n, nrm)) / rho
                else:  # at the centre d is constant and n = x - c (circle_distance's convention)
                    gx += a_n
        wp.adjoint[x] += gx
        wp.adjoint[v] += gv

    return contact_sums


def _typed(scalar):
    return _contact_sums_for(scalar, VEC2[scalar], CONTACT_VEC[scalar], STRUCTS[WORLD][scalar], STRUCTS[MODEL][scalar])


contact_sums = _typed(SCALAR_TYPES[0])
for _scalar in SCALAR_TYPES[1:]:
    contact_sums.add_overload(_typed(_scalar))


@wp.func
def unpack_contact_sums(s: Any):
    """(energy, barrier gradient, soft clearance S_j, dS_j/dx, friction) of a packed vector."""
    return s[0], wp.vector(s[1], s[2]), s[3], wp.vector(s[4], s[5]), wp.vector(s[6], s[7])


@wp.func
def raster_contact(x: Any, v: Any, b: int, model: Any, ctl: Any, world: Any):
    """The raster SDF's share of the same five sums (zero for a robot without a raster)."""
    zero = model.dhat - model.dhat
    energy = zero
    soft = zero
    grad = x - x
    soft_grad = x - x
    friction = x - x
    rid = world.raster_id[b]
    if rid >= 0:
        dhat, dc, kappa, dclip, dcap, reach = contact_constants(model)
        dr, gr = raster_distance(world.sdf, rid, world.raster_origin[rid], world.raster_res[rid], x)
        bv, bg = ipc_barrier_and_grad(dr, dhat, dc)
        sv, sg = soft_clearance_term_and_grad(dr, kappa, dclip, dcap)
        dbr = ctl.alpha_raster[b] * bg
        energy = ctl.alpha_raster[b] * bv
        grad = gr * dbr
        soft = sv
        soft_grad = gr * sg
        nr = wp.normalize(gr)
        friction = (v - nr * wp.dot(v, nr)) * wp.abs(dbr)
    return energy, grad, soft, soft_grad, friction


@wp.func
def with_raster_contact(packed: Any, x: Any, v: Any, b: int, model: Any, ctl: Any, world: Any):
    """The five sums of a sample: its circles' packed sums plus the raster's share."""
    energy, grad, soft, soft_grad, friction = unpack_contact_sums(packed)
    r_energy, r_grad, r_soft, r_soft_grad, r_friction = raster_contact(x, v, b, model, ctl, world)
    energy += r_energy
    grad += r_grad
    soft += r_soft
    soft_grad += r_soft_grad
    friction += r_friction
    return energy, grad, soft, soft_grad, friction


def _sample_contact_for(T, V, S, W, C, K):
    @wp.func
    def sample_contact(x: V, v: V, b: int, j: int, model: C, ctl: K, world: W, alpha: wp.array2d(dtype=T),
                       stored: wp.array2d(dtype=S)):
        """The five contact sums of sample j at x with velocity v over the circles and the raster
        (Algorithm 1 lines 4-10): (sum alpha b, sum alpha b' grad d, S_j, dS_j/dx, friction). The
        circles' packed sums go into ``stored[b, j]``."""
        packed = contact_sums(x, v, b, j, model, world, alpha, stored)
        stored[b, j] = packed
        return with_raster_contact(packed, x, v, b, model, ctl, world)

    @wp.func_replay(sample_contact)
    def replay_sample_contact(x: V, v: V, b: int, j: int, model: C, ctl: K, world: W, alpha: wp.array2d(dtype=T),
                              stored: wp.array2d(dtype=S)):
        """The backward's replay reads the circles' sums the forward stored (no pair loop)."""
        return with_raster_contact(stored[b, j], x, v, b, model, ctl, world)

    return sample_contact


def _typed_sample(scalar):
    return _sample_contact_for(scalar, VEC2[scalar], CONTACT_VEC[scalar], STRUCTS[WORLD][scalar],
                               STRUCTS[MODEL][scalar], STRUCTS[CONTROLS][scalar])


sample_contact = _typed_sample(SCALAR_TYPES[0])
for _scalar in SCALAR_TYPES[1:]:
    sample_contact.add_overload(_typed_sample(_scalar))
