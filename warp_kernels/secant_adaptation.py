"""The online adaptation of Algorithm 3 (lines 21-32; paper C.4, eqs. 73-87) as one Warp launch
over B robots: the active set I_t, the capped clearance target, the secant
Gauss-Newton step of zeta on its box and the port correction, one thread per robot, in float64.

The same arithmetic as the numpy reference :class:`grlsnam.navigation.adaptation.SecantAdapter`
(whose docstring gives the choices where the paper is open), with the per-robot linear solve of
eq. 79 done by a Cholesky factorisation in the thread's rows of a workspace (the system
J^T J + lambda_zeta I is symmetric positive definite); the reference uses LAPACK's LU, so the two
agree to rounding (tests/test_prepared_step.py holds them to 1e-10).

Layouts (b: robot, M: the active set's size, P = 3 + M the columns of zeta = [beta, lambda,
alpha_1..alpha_M, mu], N: the physics slots, A: the alpha table's width, Q: the secant alpha
table's rows, obstacle ids of the belief map index both tables):

    j_base (B, 3, 3)   secant columns of beta, lambda, mu        j_alpha (B, Q, 3) per obstacle id
    p_port (B, 3)      the port's secant P                       prev_* the previous step's values
    work (B, P, P + N_WORK_EXTRA) a robot's rows of the solve (see N_WORK_EXTRA)
"""

from typing import Any

import warp as wp

# data, not differentiated: no kernel of this module has a backward (half the compile time)
wp.set_module_options({"enable_backward": False})

# a robot's workspace rows work[b, j, :], one per column j < P of zeta: the system A (P columns),
# then rhs, dz, zeta, mask, J[0..2, j], the solve's mask (before it, the secant's dz_alpha) and
# blocked (before it, has_prev)
N_WORK_EXTRA = 9


@wp.struct
class AdaptParams:
    rho: wp.float64
    rho_port: wp.float64
    lambda_zeta: wp.float64
    lambda_u: wp.float64
    eps: wp.float64
    m_safe: wp.float64
    m_floor: wp.float64
    v_min: wp.float64
    v_max: wp.float64
    eps_prog: wp.float64
    u_max: wp.float64
    arrive_distance: wp.float64
    secant_port: wp.int32
    sign_floor: wp.int32      # 1: the secant entries keep their prior's sign (sign boxes)
    dhat: wp.float64          # the active set's reach
    extent0: wp.float64       # the ring's extent at scale 1
    s_min: wp.float64
    use_port: wp.int32        # 0: the port ablation (the port stays 0)
    max_active: wp.int32      # M


@wp.struct
class SecantBoxes:
    """The per-column step sizes and boxes of zeta (P,), the priors of J and the (lo, hi) sign
    boxes of the secant entries (first axis 2), fixed by the configuration."""
    kappa: wp.array(dtype=wp.float64)
    lo: wp.array(dtype=wp.float64)
    hi: wp.array(dtype=wp.float64)
    prior_base: wp.array2d(dtype=wp.float64)
    prior_alpha: wp.array(dtype=wp.float64)
    sign_base: wp.array3d(dtype=wp.float64)
    sign_alpha: wp.array2d(dtype=wp.float64)
    sign_port: wp.array2d(dtype=wp.float64)


@wp.struct
class SecantState:
    """The adapter's state per robot (the module docstring's layouts), its workspace and the
    step's outputs: the new alpha of each active slot, the residual and the port u."""
    j_base: wp.array3d(dtype=wp.float64)
    j_alpha: wp.array3d(dtype=wp.float64)
    p_port: wp.array2d(dtype=wp.float64)
    prev_y: wp.array2d(dtype=wp.float64)
    prev_valid: wp.array(dtype=wp.int32)
    prev_base: wp.array2d(dtype=wp.float64)
    prev_ids: wp.array2d(dtype=wp.int64)
    prev_vals: wp.array2d(dtype=wp.float64)
    prev_u: wp.array(dtype=wp.float64)
    prev2_u: wp.array(dtype=wp.float64)
    prev_dist: wp.array(dtype=wp.float64)
    work: wp.array3d(dtype=wp.float64)
    alpha_out: wp.array2d(dtype=wp.float64)
    residual: wp.array2d(dtype=wp.float64)
    u: wp.array(dtype=wp.float64)


@wp.func
def arrival_taper(dist: wp.float64, arrive: wp.float64):
    if arrive > wp.float64(0.0):
        return wp.min(wp.float64(1.0), dist / arrive)
    return wp.float64(1.0)


@wp.func
def finite3(v: wp.vec3d):
    return wp.isfinite(v[0]) and wp.isfinite(v[1]) and wp.isfinite(v[2])


@wp.func
def grid_lookup(stack: wp.array3d(dtype=wp.float64), origin: wp.array(dtype=wp.vec2d),
                res: wp.array(dtype=wp.float64), shape: wp.array(dtype=wp.vec2i), b: int, x: wp.vec2d):
    """The known map's clearance at x (robot b's last-plan map, clamped to its grid), as
    ``ClearanceStack.lookup``."""
    w = shape[b][0]
    h = shape[b][1]
    ix = wp.clamp(int(wp.floor((x[0] - origin[b][0]) / res[b])), 0, w - 1)
    iy = wp.clamp(int(wp.floor((x[1] - origin[b][1]) / res[b])), 0, h - 1)
    return stack[b, iy, ix]


@wp.func
def tikhonov(work: wp.array3d(dtype=wp.float64), b: int, P: int, lam: wp.float64, dy: wp.vec3d, use_blocked: int):
    """(J^T J + lam I)^-1 J^T dy over the columns in the mask (eq. 79), by Cholesky, into the dz
    column; columns outside the mask (and, with ``use_blocked``, the blocked ones) get dz = 0.
    Returns whether the system was finite and not overflowing (else dz = 0)."""
    C = P  # first extra column
    ok = int(1)
    for j in range(P):
        mj = work[b, j, C + 3]
        if use_blocked == 1 and work[b, j, C + 8] > wp.float64(0.0):
            mj = wp.float64(0.0)
        work[b, j, C + 7] = mj   # the mask of this solve
    for j in range(P):
        r = wp.float64(0.0)
        for i in range(3):
            r += work[b, j, C + 4 + i] * work[b, j, C + 7] * dy[i]
        work[b, j, C + 0] = r
        if not wp.isfinite(r) or wp.abs(r) >= wp.float64(1e12):
            ok = 0
        for k in range(P):
            a = wp.float64(0.0)
            for i in range(3):
                a += work[b, j, C + 4 + i] * work[b, j, C + 7] * work[b, k, C + 4 + i] * work[b, k, C + 7]
            if j == k:
                a += lam
            work[b, j, k] = a
            if not wp.isfinite(a) or wp.abs(a) >= wp.float64(1e12):
                ok = 0
    if ok == 0:
        for j in range(P):
            work[b, j, C + 1] = wp.float64(0.0)
        return 0
    # Cholesky A = L L^T in the lower triangle (A is SPD: lam > 0)
    for j in range(P):
        s = work[b, j, j]
        for k in range(j):
            s -= work[b, j, k] * work[b, j, k]
        d = wp.sqrt(s)
        work[b, j, j] = d
        for i in range(j + 1, P):
            s2 = work[b, i, j]
            for k in range(j):
                s2 -= work[b, i, k] * work[b, j, k]
            work[b, i, j] = s2 / d
    # forward then backward substitution, into the dz column
    for j in range(P):
        s = work[b, j, C + 0]
        for k in range(j):
            s -= work[b, j, k] * work[b, k, C + 1]
        work[b, j, C + 1] = s / work[b, j, j]
    for jj in range(P):
        j = P - 1 - jj
        s = work[b, j, C + 1]
        for k in range(j + 1, P):
            s -= work[b, k, j] * work[b, k, C + 1]
        work[b, j, C + 1] = s / work[b, j, j]
    for j in range(P):
        work[b, j, C + 1] = work[b, j, C + 1] * work[b, j, C + 7]
    return 1


@wp.func
def reset_prior(j_base: wp.array3d(dtype=wp.float64), j_alpha: wp.array3d(dtype=wp.float64),
                prior_base: wp.array2d(dtype=wp.float64), prior_alpha: wp.array(dtype=wp.float64), b: int):
    for i in range(3):
        for k in range(3):
            j_base[b, i, k] = prior_base[i, k]
    for q in range(j_alpha.shape[1]):
        for i in range(3):
            j_alpha[b, q, i] = prior_alpha[i]


@wp.func
def signed(v: wp.float64, lo: wp.float64, hi: wp.float64):
    return wp.min(wp.max(v, lo), hi)


@wp.func
def secant_step(prm: AdaptParams, boxes: SecantBoxes, st: SecantState, b: int, active: int, clr: wp.float64,
                dist: wp.float64, speed: wp.float64, m_target: wp.float64, port_applied: wp.float64,
                ids: wp.array2d(dtype=wp.int64), vals: wp.array2d(dtype=wp.float64),
                beta: wp.array(dtype=wp.float64), lam: wp.array(dtype=wp.float64), mu: wp.array(dtype=wp.float64)):
    """SecantAdapter.step for robot b (the numpy reference's order, line for line): targets,
    the secant update of J (75-76) with the sign boxes, the box-aware solve of eq. 79 and the
    projected update (80), the port's secant (85) and the port (82-84). Writes beta, lam, mu,
    the alpha of each active slot into ``st.alpha_out``, the residual and u; updates the state."""
    kappa, lo, hi = boxes.kappa, boxes.lo, boxes.hi
    prior_base, prior_alpha = boxes.prior_base, boxes.prior_alpha
    sign_base, sign_alpha, sign_port = boxes.sign_base, boxes.sign_alpha, boxes.sign_port
    j_base, j_alpha, p_port, prev_y, prev_valid = st.j_base, st.j_alpha, st.p_port, st.prev_y, st.prev_valid
    prev_base, prev_ids, prev_vals = st.prev_base, st.prev_ids, st.prev_vals
    prev_u, prev2_u, prev_dist = st.prev_u, st.prev2_u, st.prev_dist
    work, alpha_out, residual, u_out = st.work, st.alpha_out, st.residual, st.u
    M = prm.max_active
    P = 3 + M
    C = P
    on = active != 0
    # targets dy_des = y* - y
    m = wp.min(m_target, prm.m_safe)
    taper = arrival_taper(dist, prm.arrive_distance)
    eps_prog = prm.eps_prog * taper
    progress = eps_prog
    if wp.isfinite(prev_dist[b]):
        progress = prev_dist[b] - dist
    want = speed
    if clr >= m:
        want = wp.max(speed, prm.v_min * taper)
    want = wp.min(want, prm.v_max)
    dy = wp.vec3d(wp.min(clr - m, wp.float64(0.0)), -wp.max(eps_prog - progress, wp.float64(0.0)), -want + speed)
    y = wp.vec3d(-clr, dist, -speed)
    base = wp.vec3d(beta[b], lam[b], mu[b])
    py = wp.vec3d(prev_y[b, 0], prev_y[b, 1], prev_y[b, 2])
    pb = wp.vec3d(prev_base[b, 0], prev_base[b, 1], prev_base[b, 2])

    # the secant update of the columns whose parameter moved (75-76)
    dz_base = base - pb
    nz = wp.dot(dz_base, dz_base)
    for s in range(M):
        work[b, s, C + 8] = wp.float64(0.0)   # has_prev and dz_alpha (scratch until the solve)
        work[b, s, C + 7] = wp.float64(0.0)
        if ids[b, s] >= wp.int64(0) and on:
            for s2 in range(M):
                if prev_ids[b, s2] == ids[b, s]:
                    work[b, s, C + 8] = wp.float64(1.0)
                    work[b, s, C + 7] = vals[b, s] - prev_vals[b, s2]
            nz += work[b, s, C + 7] * work[b, s, C + 7]
    upd = on and prev_valid[b] != 0 and finite3(py) and nz > wp.float64(1e-12)
    broken = int(0)
    if upd:
        dyv = y - py
        scale = wp.float64(1.0) / (nz + prm.eps)
        for i in range(3):
            for k in range(3):
                v = prm.rho * j_base[b, i, k] + (wp.float64(1.0) - prm.rho) * (dyv[i] * (dz_base[k] * scale))
                if wp.isnan(v):   # numpy's clip keeps a NaN (an inf beyond a finite bound is clipped)
                    broken = 1
                if prm.sign_floor != 0:
                    v = signed(v, sign_base[0, i, k], sign_base[1, i, k])
                j_base[b, i, k] = v
                if not wp.isfinite(v):
                    broken = 1
        for s in range(M):
            if work[b, s, C + 8] > wp.float64(0.0):
                q = int(ids[b, s])
                for i in range(3):
                    v = prm.rho * j_alpha[b, q, i] + (wp.float64(1.0) - prm.rho) * (dyv[i] * (work[b, s, C + 7] * scale))
                    if wp.isnan(v):
                        broken = 1
                    if prm.sign_floor != 0:
                        v = signed(v, sign_alpha[0, i], sign_alpha[1, i])
                    j_alpha[b, q, i] = v
                    if not wp.isfinite(v):
                        broken = 1
    if broken != 0:
        reset_prior(j_base, j_alpha, prior_base, prior_alpha, b)
    if on:
        prev_valid[b] = 1
        for k in range(3):
            prev_base[b, k] = base[k]
        for s in range(M):
            prev_ids[b, s] = wp.int64(-1)
            if ids[b, s] >= wp.int64(0):
                prev_ids[b, s] = ids[b, s]
            prev_vals[b, s] = vals[b, s]

    # J (3, P), zeta, the mask: columns beta, lambda, the alpha slots, mu
    for j in range(P):
        zj = wp.float64(0.0)
        mj = wp.float64(0.0)
        for i in range(3):
            work[b, j, C + 4 + i] = wp.float64(0.0)
        if j == 0 or j == 1 or j == P - 1:
            k = j
            if j == P - 1:
                k = 2
            zj = base[k]
            if on:
                mj = wp.float64(1.0)
            for i in range(3):
                work[b, j, C + 4 + i] = j_base[b, i, k]
        else:
            s = j - 2
            if ids[b, s] >= wp.int64(0) and on:
                zj = vals[b, s]
                mj = wp.float64(1.0)
                for i in range(3):
                    work[b, j, C + 4 + i] = j_alpha[b, int(ids[b, s]), i]
        work[b, j, C + 2] = zj
        work[b, j, C + 3] = mj
        work[b, j, C + 8] = wp.float64(0.0)   # blocked
    ok = tikhonov(work, b, P, prm.lambda_zeta, dy, 0)
    any_blocked = int(0)
    for j in range(P):
        if work[b, j, C + 3] > wp.float64(0.0):
            zj = work[b, j, C + 2]
            dzj = work[b, j, C + 1]
            if (zj <= lo[j] and dzj < wp.float64(0.0)) or (zj >= hi[j] and dzj > wp.float64(0.0)):
                work[b, j, C + 8] = wp.float64(1.0)
                any_blocked = 1
    if any_blocked != 0:
        ok2 = tikhonov(work, b, P, prm.lambda_zeta, dy, 1)
        ok = ok * ok2
    if ok == 0:
        reset_prior(j_base, j_alpha, prior_base, prior_alpha, b)
    r = wp.vec3d(dy[0], dy[1], dy[2])
    for j in range(P):
        zj = work[b, j, C + 2]
        dzj = work[b, j, C + 1]
        mj = work[b, j, C + 3]
        nj = zj
        if mj > wp.float64(0.0):
            nj = wp.min(wp.max(zj + kappa[j] * dzj, lo[j]), hi[j])
        for i in range(3):
            r[i] = r[i] - work[b, j, C + 4 + i] * mj * dzj
        work[b, j, C + 2] = nj   # zeta's new value
    if ok == 0:
        r = wp.vec3d(wp.float64(0.0), wp.float64(0.0), wp.float64(0.0))
    for i in range(3):
        residual[b, i] = r[i]

    # the port: P's secant (85), then u (82-84)
    if prm.secant_port != 0:
        du = port_applied - prev2_u[b]
        if wp.abs(du) > wp.float64(1e-9) and finite3(py) and finite3(y) and on:
            f = du / (du * du + prm.eps)
            for i in range(3):
                p_port[b, i] = prm.rho_port * p_port[b, i] + (wp.float64(1.0) - prm.rho_port) * ((y[i] - py[i]) * f)
        for i in range(3):
            p_port[b, i] = signed(p_port[b, i], sign_port[0, i], sign_port[1, i])
    num = wp.float64(0.0)
    den = wp.float64(0.0)
    for i in range(3):
        num += p_port[b, i] * r[i]
        den += p_port[b, i] * p_port[b, i]
    u = num / (den + prm.lambda_u)
    if not wp.isfinite(u):
        u = wp.float64(0.0)
    u = wp.min(wp.max(u, -prm.u_max), prm.u_max)
    if not on:
        u = wp.float64(0.0)
    u_out[b] = u
    if on:
        prev2_u[b] = port_applied
        prev_u[b] = u
        for i in range(3):
            prev_y[b, i] = y[i]
        prev_dist[b] = dist
        beta[b] = work[b, 0, C + 2]
        lam[b] = work[b, 1, C + 2]
        mu[b] = work[b, P - 1, C + 2]
    for s in range(M):
        if on:
            alpha_out[b, s] = work[b, 2 + s, C + 2]
        else:
            alpha_out[b, s] = vals[b, s]


@wp.kernel
def secant_step_kernel(prm: AdaptParams, boxes: SecantBoxes, st: SecantState, active: wp.array(dtype=wp.int32),
                       clr: wp.array(dtype=wp.float64), dist: wp.array(dtype=wp.float64),
                       speed: wp.array(dtype=wp.float64), m_target: wp.array(dtype=wp.float64),
                       port_applied: wp.array(dtype=wp.float64), ids: wp.array2d(dtype=wp.int64),
                       vals: wp.array2d(dtype=wp.float64), beta: wp.array(dtype=wp.float64),
                       lam: wp.array(dtype=wp.float64), mu: wp.array(dtype=wp.float64)):
    """The secant step alone, on given observables and active sets (the reference's interface)."""
    b = wp.tid()
    secant_step(prm, boxes, st, b, active[b], clr[b], dist[b], speed[b], m_target[b], port_applied[b], ids, vals,
                beta, lam, mu)


@wp.func
def pick_active_set(b: int, center: wp.vec2d, extent: wp.float64, dhat: wp.float64, M: int,
                    slot_ids: wp.array2d(dtype=wp.int64), slot_circles: wp.array3d(dtype=wp.float64),
                    taken: wp.array2d(dtype=wp.int32), active_ids: wp.array2d(dtype=wp.int64)):
    """I_t (Algorithm 3 line 21): the physics-slot obstacles within d_hat of the ring, nearest
    first (ties: the lower slot), at most M, padded with -1."""
    N = slot_ids.shape[1]
    for n in range(N):
        taken[b, n] = 0
    for s in range(M):
        best = int(-1)
        best_gap = wp.float64(0.0)
        for n in range(N):
            if slot_ids[b, n] >= wp.int64(0) and taken[b, n] == 0:
                c = wp.vec2d(slot_circles[b, n, 0], slot_circles[b, n, 1])
                gap = wp.length(c - center) - slot_circles[b, n, 2] - extent
                if gap <= dhat and (best < 0 or gap < best_gap):
                    best = n
                    best_gap = gap
        active_ids[b, s] = wp.int64(-1)
        if best >= 0:
            taken[b, best] = 1
            active_ids[b, s] = slot_ids[b, best]


@wp.kernel
def navigator_adaptation_kernel(
        prm: AdaptParams, boxes: SecantBoxes, st: SecantState, active: wp.array(dtype=wp.int32),
        center: wp.array(dtype=wp.vec2d), scale: wp.array(dtype=wp.float64), clr: wp.array(dtype=wp.float64),
        dist: wp.array(dtype=wp.float64), speed: wp.array(dtype=wp.float64), scene_goal: wp.array(dtype=wp.vec2d),
        slot_ids: wp.array2d(dtype=wp.int64), slot_circles: wp.array3d(dtype=wp.float64),
        alpha_table: wp.array2d(dtype=wp.float64), alpha_empty: wp.float64,
        clear_stack: wp.array3d(dtype=wp.float64), clear_origin: wp.array(dtype=wp.vec2d),
        clear_res: wp.array(dtype=wp.float64), clear_shape: wp.array(dtype=wp.vec2i),
        beta: wp.array(dtype=wp.float64), lam: wp.array(dtype=wp.float64), mu: wp.array(dtype=wp.float64),
        port: wp.array(dtype=wp.float64), taken: wp.array2d(dtype=wp.int32), active_ids: wp.array2d(dtype=wp.int64),
        vals: wp.array2d(dtype=wp.float64), m_target: wp.array(dtype=wp.float64),
        ctl_beta: wp.array(dtype=Any), ctl_lam: wp.array(dtype=Any), ctl_mu: wp.array(dtype=Any),
        ctl_alpha: wp.array2d(dtype=Any)):
    """One navigator step's adaptation for robot b (what the numpy navigator's ``_adapt`` did): the active set,
    the capped clearance target m_target (``Navigator.clearance_target``), the secant step, the
    alpha table's update for the active set, and the controls the next physics step reads."""
    b = wp.tid()
    M = prm.max_active
    x = center[b]
    pick_active_set(b, x, scale[b] * prm.extent0, prm.dhat, M, slot_ids, slot_circles, taken, active_ids)
    for s in range(M):
        vals[b, s] = wp.float64(0.0)
        if active_ids[b, s] >= wp.int64(0):
            vals[b, s] = alpha_table[b, int(active_ids[b, s])]
    g = scene_goal[b]
    ahead = grid_lookup(clear_stack, clear_origin, clear_res, clear_shape, b, g) + wp.max(
        wp.float64(0.0), wp.length(x - g) - prm.arrive_distance)
    free = wp.min(grid_lookup(clear_stack, clear_origin, clear_res, clear_shape, b, x), ahead)
    mt = wp.max(prm.m_floor, free - prm.s_min * prm.extent0)
    m_target[b] = mt
    applied = wp.float64(0.0)
    if prm.use_port != 0:
        applied = port[b]
    secant_step(prm, boxes, st, b, active[b], clr[b], dist[b], speed[b], mt, applied, active_ids, vals, beta, lam, mu)
    if prm.use_port != 0 and active[b] != 0:
        port[b] = st.u[b]
    if active[b] != 0:
        for s in range(M):
            if active_ids[b, s] >= wp.int64(0):
                alpha_table[b, int(active_ids[b, s])] = st.alpha_out[b, s]
    ctl_beta[b] = type(ctl_beta[b])(beta[b])
    ctl_lam[b] = type(ctl_lam[b])(lam[b])
    ctl_mu[b] = type(ctl_mu[b])(mu[b])
    for n in range(slot_ids.shape[1]):
        a = alpha_empty
        if slot_ids[b, n] >= wp.int64(0):
            a = alpha_table[b, int(slot_ids[b, n])]
        ctl_alpha[b, n] = type(ctl_alpha[b, n])(a)
