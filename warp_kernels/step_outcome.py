"""A navigator step's bookkeeping as Warp launches over B robots (Algorithm 3 line 4's port
input, the observables y_t of eq. 73, the E.3 termination rules, the conservative advancement's
safety counts and the step log), so that between events a step needs no Python per robot.

- :func:`port_input_kernel`: the port force u_f u_hat on the centre, u_hat towards the current goal.
- :func:`copy_clearance_kernel`: a clearance as float64.
- :func:`step_observables_kernel`: the robustness levels' velocity kick, then clr, dist, speed.
- :func:`step_outcome_kernel`: the stuck window, the true-map contact, the termination of each
  robot (the first of ENDINGS that holds; finished robots are masked), the safety counts and one
  row of the step log per robot in a preallocated chunk (read back by the navigator in chunks).

The numpy rules (``grlsnam.navigation.episode.termination_reason`` and ``is_stuck``, and
tests/navigator_step_reference.py's ``SafetyCount``) are the reference these kernels are tested
against (tests/test_prepared_step.py).
"""

from typing import Any

import warp as wp

# data, not differentiated: no kernel of this module has a backward (half the compile time)
wp.set_module_options({"enable_backward": False})

# termination codes: 0 while the episode goes on, else 1 + the index in episode.ENDINGS
END_NUMERICAL, END_COLLISION, END_SUCCESS, END_STUCK, END_TIMEOUT = 1, 2, 3, 4, 5

# the step log's columns (grlsnam.navigation.episode.StepLog.FIELDS, in order, with their widths)
LOG_LAYOUT = (("t", 1), ("center", 2), ("theta", 1), ("scale", 1), ("stage", 1), ("window", 3), ("beta", 1),
              ("lam", 1), ("mu", 1), ("port", 1), ("alpha_mean", 1), ("y", 3), ("residual", 3),
              ("clearance_sensed", 1), ("clearance_true", 1), ("speed", 1), ("f_goal", 1), ("f_barrier", 1),
              ("hamiltonian", 1), ("n_known", 1), ("n_active", 1), ("frame_speed", 1), ("contact", 1))
LOG_COLUMNS = sum(width for _, width in LOG_LAYOUT)
C_T, C_CENTER, C_THETA, C_SCALE, C_STAGE, C_WINDOW, C_BETA, C_LAM, C_MU, C_PORT = 0, 1, 3, 4, 5, 6, 9, 10, 11, 12
C_ALPHA, C_Y, C_RESIDUAL, C_SENSED, C_TRUE, C_SPEED, C_FGOAL, C_FBARRIER = 13, 14, 17, 20, 21, 22, 23, 24
C_H, C_KNOWN, C_NACTIVE, C_FRAME, C_CONTACT = 25, 26, 27, 28, 29
# the kernel's column constants are the layout's offsets (a field added to one must be added to both)
assert [C_T, C_CENTER, C_THETA, C_SCALE, C_STAGE, C_WINDOW, C_BETA, C_LAM, C_MU, C_PORT, C_ALPHA, C_Y, C_RESIDUAL,
        C_SENSED, C_TRUE, C_SPEED, C_FGOAL, C_FBARRIER, C_H, C_KNOWN, C_NACTIVE, C_FRAME, C_CONTACT] == [
    sum(w for _, w in LOG_LAYOUT[:i]) for i in range(len(LOG_LAYOUT))]


@wp.kernel
def port_input_kernel(port: wp.array(dtype=wp.float64), goal: wp.array(dtype=Any), center: wp.array(dtype=Any),
                      use_port: int, ctl_port: wp.array(dtype=Any)):
    """u_f u_hat per robot (``coefficients.port_direction``): the scalar port along the unit vector
    from the centre to the current goal (the waypoint); zero in the port ablation."""
    b = wp.tid()
    g = goal[b]
    c = center[b]
    dx = wp.float64(g[0]) - wp.float64(c[0])
    dy = wp.float64(g[1]) - wp.float64(c[1])
    n = wp.max(wp.sqrt(dx * dx + dy * dy), wp.float64(1e-9))
    u = wp.float64(0.0)
    if use_port != 0:
        u = port[b]
    out = ctl_port[b]
    out[0] = type(out[0])(u * (dx / n))
    out[1] = type(out[1])(u * (dy / n))
    ctl_port[b] = out


@wp.kernel
def copy_clearance_kernel(clear: wp.array(dtype=Any), out: wp.array(dtype=wp.float64)):
    """A clearance query's output as float64 (the shape rollout's fresh start clearance)."""
    b = wp.tid()
    out[b] = wp.float64(clear[b])


@wp.kernel
def step_observables_kernel(active: wp.array(dtype=wp.int32), center: wp.array(dtype=Any),
                            p_center: wp.array(dtype=Any), scale: wp.array(dtype=Any),
                            kick: wp.array2d(dtype=wp.vec2d), steps: wp.array(dtype=wp.int32), use_kick: int,
                            mass_center: wp.float64, clear_sensed: wp.array(dtype=Any),
                            shape_end: wp.array2d(dtype=Any), start_clear: wp.array(dtype=wp.float64),
                            shape_clear: wp.array(dtype=wp.float64), fresh: int, scene_goal: wp.array(dtype=wp.vec2d),
                            center64: wp.array(dtype=wp.vec2d), scale64: wp.array(dtype=wp.float64),
                            clr: wp.array(dtype=wp.float64), dist: wp.array(dtype=wp.float64),
                            speed: wp.array(dtype=wp.float64)):
    """After the physics step: the velocity kick of the robustness levels (a momentum m kick on
    active robots, row ``steps mod chunk`` of the drawn chunk), then eq. 73's observables with the
    shape policy's clearance: clr = min(sensed clearance, the shape rollout's least clearance,
    its start included; ``fresh``: the rollout ran this step, else its last value stands)."""
    b = wp.tid()
    pc = p_center[b]
    px = wp.float64(pc[0])
    py = wp.float64(pc[1])
    if use_kick != 0 and active[b] != 0:
        k = kick[steps[b] % kick.shape[0], b]
        px = px + mass_center * k[0]
        py = py + mass_center * k[1]
        pc[0] = type(pc[0])(px)
        pc[1] = type(pc[1])(py)
        p_center[b] = pc
    c = center[b]
    x = wp.vec2d(wp.float64(c[0]), wp.float64(c[1]))
    center64[b] = x
    scale64[b] = wp.float64(scale[b])
    speed[b] = wp.sqrt(px * px + py * py) / mass_center
    dist[b] = wp.length(x - scene_goal[b])
    if fresh != 0:
        m = start_clear[b]
        for i in range(shape_end.shape[0]):
            m = wp.min(m, wp.float64(shape_end[i, b]))
        shape_clear[b] = m
    cs = wp.float64(clear_sensed[b])
    clr[b] = wp.min(cs, shape_clear[b])
    start_clear[b] = cs   # the next step's rollout starts from this state: its clearance is known


@wp.func
def grid_occupied(grid: wp.array3d(dtype=wp.uint8), origin: wp.array(dtype=wp.vec2d), res: wp.array(dtype=wp.float64),
                  shape: wp.array(dtype=wp.vec2i), b: int, x: wp.vec2d):
    """``Occupancy.occupied_at`` of robot b's true raster (no raster: shape 0 x 0, never occupied)."""
    ix = int(wp.floor((x[0] - origin[b][0]) / res[b]))
    iy = int(wp.floor((x[1] - origin[b][1]) / res[b]))
    if ix < 0 or iy < 0 or ix >= shape[b][0] or iy >= shape[b][1]:
        return False
    return grid[b, iy, ix] != wp.uint8(0)


@wp.kernel
def step_outcome_kernel(
        active: wp.array(dtype=wp.int32), steps: wp.array(dtype=wp.int32), t_max: int, log_every: int,
        through_contact: int, goal_tolerance: wp.float64, stuck_window: int, stuck_distance: wp.float64,
        stuck_path: wp.float64, numerical: wp.array(dtype=wp.int32),
        center64: wp.array(dtype=wp.vec2d), scale64: wp.array(dtype=wp.float64), theta: wp.array(dtype=Any),
        clr: wp.array(dtype=wp.float64), dist: wp.array(dtype=wp.float64), speed: wp.array(dtype=wp.float64),
        clear_sensed: wp.array(dtype=Any), clear_true: wp.array(dtype=Any), eta: wp.array(dtype=Any),
        start_gap: wp.array(dtype=Any),
        truth: wp.array3d(dtype=wp.float64), occ: wp.array3d(dtype=wp.uint8), occ_origin: wp.array(dtype=wp.vec2d),
        occ_res: wp.array(dtype=wp.float64), occ_shape: wp.array(dtype=wp.vec2i),
        stage_index: wp.array(dtype=wp.int32), window: wp.array2d(dtype=wp.float64), n_known: wp.array(dtype=wp.int32),
        beta: wp.array(dtype=wp.float64), lam: wp.array(dtype=wp.float64), mu: wp.array(dtype=wp.float64),
        port: wp.array(dtype=wp.float64), active_ids: wp.array2d(dtype=wp.int64),
        alpha_table: wp.array2d(dtype=wp.float64), residual: wp.array2d(dtype=wp.float64),
        f_goal: wp.array(dtype=Any), f_center: wp.array(dtype=Any), log_forces: int,
        stage_exit: wp.array(dtype=wp.vec2d), stage_is_last: wp.array(dtype=wp.int32), advance: wp.float64,
        history: wp.array2d(dtype=wp.vec2d), counts: wp.array2d(dtype=wp.int32), min_eta: wp.array(dtype=wp.float64),
        termination: wp.array(dtype=wp.int32), end_step: wp.array(dtype=wp.int32), flags: wp.array(dtype=wp.int32),
        log: wp.array3d(dtype=wp.float64), log_mask: wp.array2d(dtype=wp.int32)):
    """The end of one step for robot b: E.3's rules on the true map, the safety counts, the log
    row (``log[row, b]``, row = (t - 1) mod chunk) and the flags the navigator reads (1: the episode
    ended this step, 2: the centre is at its stage exit, so the stage manager must look)."""
    b = wp.tid()
    t = steps[b] + 1
    steps[b] = t
    on = active[b] != 0
    x = center64[b]
    W = stuck_window
    slot = t % (W + 1)
    history[slot, b] = x
    # contact: a sample in a true obstacle, or the centre inside one (a ring wrapped round it)
    inside = grid_occupied(occ, occ_origin, occ_res, occ_shape, b, x)
    for n in range(truth.shape[1]):
        if wp.length(wp.vec2d(truth[b, n, 0], truth[b, n, 1]) - x) - truth[b, n, 2] < wp.float64(0.0):
            inside = True
    cs = wp.float64(clear_sensed[b])
    contact = wp.float64(clear_true[b]) < wp.float64(0.0) or inside
    # the safety counts (episode.SAFETY_FIELDS): penetrations, overlaps, unsensed contacts, guarded steps
    e = wp.float64(eta[b])
    g0 = wp.float64(start_gap[b])
    if on:
        if g0 > wp.float64(0.0) and cs < wp.float64(0.0):
            counts[b, 0] = counts[b, 0] + 1
        if g0 <= wp.float64(0.0):
            counts[b, 1] = counts[b, 1] + 1
        if contact and cs >= wp.float64(0.0):
            counts[b, 2] = counts[b, 2] + 1
        if e < wp.float64(1.0):
            counts[b, 3] = counts[b, 3] + 1
        min_eta[b] = wp.min(min_eta[b], e)
    # stuck (episode.is_stuck) on the last W + 1 centres, newest first
    stuck = False
    if t > W:
        oldest = history[(t - W) % (W + 1), b]
        net = wp.length(x - oldest)
        travelled = wp.float64(0.0)
        for k in range(W):
            travelled += wp.length(history[(t - k) % (W + 1), b] - history[(t - k - 1) % (W + 1), b])
        stuck = net < stuck_distance and (stuck_path < wp.float64(0.0) or travelled < stuck_path)
    code = int(0)
    if numerical[b] != 0:
        code = END_NUMERICAL
    elif contact and through_contact == 0:
        code = END_COLLISION
    elif dist[b] < goal_tolerance:
        code = END_SUCCESS
    elif stuck:
        code = END_STUCK
    elif t >= t_max:
        code = END_TIMEOUT
    ending = on and code != 0
    f = int(0)
    if ending:
        termination[b] = code
        end_step[b] = t
        f = 1
    if on and stage_is_last[b] == 0 and wp.length(x - stage_exit[b]) < advance + wp.float64(1e-6):
        f = f + 2
    flags[b] = f
    row = (t - 1) % log.shape[0]
    record = on and (((t - 1) % log_every) == 0 or ending)
    log_mask[row, b] = 0
    if record:
        log_mask[row, b] = 1
        nan = wp.float64(wp.nan)
        log[row, b, C_T] = wp.float64(t)
        log[row, b, C_CENTER] = x[0]
        log[row, b, C_CENTER + 1] = x[1]
        log[row, b, C_THETA] = wp.float64(theta[b])
        log[row, b, C_SCALE] = scale64[b]
        log[row, b, C_STAGE] = wp.float64(stage_index[b])
        for k in range(3):
            log[row, b, C_WINDOW + k] = window[b, k]
            log[row, b, C_RESIDUAL + k] = residual[b, k]
        log[row, b, C_BETA] = beta[b]
        log[row, b, C_LAM] = lam[b]
        log[row, b, C_MU] = mu[b]
        log[row, b, C_PORT] = port[b]
        n_act = int(0)
        a_sum = wp.float64(0.0)
        for s in range(active_ids.shape[1]):
            if active_ids[b, s] >= wp.int64(0):
                n_act += 1
                a_sum += alpha_table[b, int(active_ids[b, s])]
        log[row, b, C_ALPHA] = nan
        if n_act > 0:
            log[row, b, C_ALPHA] = a_sum / wp.float64(n_act)
        log[row, b, C_Y] = -clr[b]
        log[row, b, C_Y + 1] = dist[b]
        log[row, b, C_Y + 2] = -speed[b]
        log[row, b, C_SENSED] = cs
        log[row, b, C_TRUE] = wp.float64(clear_true[b])
        log[row, b, C_SPEED] = speed[b]
        log[row, b, C_FGOAL] = nan
        log[row, b, C_FBARRIER] = nan
        if log_forces != 0:
            fg = f_goal[b]
            fc = f_center[b]
            gx = wp.float64(fg[0])
            gy = wp.float64(fg[1])
            bx = wp.float64(fc[0]) - gx
            by = wp.float64(fc[1]) - gy
            log[row, b, C_FGOAL] = wp.sqrt(gx * gx + gy * gy)
            log[row, b, C_FBARRIER] = wp.sqrt(bx * bx + by * by)
        log[row, b, C_H] = nan
        log[row, b, C_KNOWN] = wp.float64(n_known[b])
        log[row, b, C_NACTIVE] = wp.float64(n_act)
        log[row, b, C_FRAME] = nan
        log[row, b, C_CONTACT] = wp.float64(0.0)
        if contact:
            log[row, b, C_CONTACT] = wp.float64(1.0)
