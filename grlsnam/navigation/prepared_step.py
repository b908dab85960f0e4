"""A navigator step between events as a fixed sequence of prepared Warp launches (Algorithm 3
lines 9-32 for all B robots at once; docs/navigator.md, "The prepared step").

Events (a sensing query every T_y, a stage start, a re-plan, a new obstacle's alpha, an episode's
end) run in Python (:class:`~grlsnam.navigation.navigator.Navigator`); everything else is replayed
from launches recorded once (``record_cmd``) on arrays that stay bound, one set per parity of the
simulator's two state buffers:

    port input u_f u_hat            (warp_kernels.step_outcome.port_input_kernel)
    physics step                    (RingSimulator: contact, forces, conservative advancement, Euler)
    shape policy pi_o               (T_o = 1: forces, fraction and Euler on the physics step's contact
                                     pass; else a T_o-step RingRollout from the simulator's buffer)
    clearances (sensed, true), goal force of the step's start (PreparedQuery)
    observables y_t                 (step_observables_kernel, with the robustness kick)
    adaptation                      (warp_kernels.secant_adaptation.navigator_adaptation_kernel)
    termination, safety, log row    (step_outcome_kernel)

Finished robots are masked in the kernels (``controls.active``); the log is written into a chunk of
``LOG_CHUNK`` rows and read back when the chunk is full or the run ends; Python reads one (B,)
array of flags per step (an episode ended; a robot reached its stage exit).
"""

from __future__ import annotations

import numpy as np
import warp as wp

import warp_kernels  # noqa: F401
from warp_kernels import secant_adaptation as ka
from warp_kernels import step_outcome as ko

from .. import physics as ph
from ..coefficients import E2_DEFAULTS
from ..physics.state import HostMirror
from .episode import ENDINGS, SAFETY_FIELDS, StepLog
from .prepared_adaptation import PreparedSecantAdapter

LOG_CHUNK = 64      # log rows kept on the device between read-backs
CAPTURE_AFTER = 64  # a launch sequence is captured into a graph on its 64th use


def _occupancy_stack(scenes):
    """(grid (B, H, W) uint8, origin (B, 2), resolution (B,), (w, h) (B, 2)) of the scenes' true
    rasters; a scene without one gets a 0 x 0 grid (never occupied)."""
    occ = [s.occupancy for s in scenes]
    shapes = np.array([(o.grid.shape[1], o.grid.shape[0]) if o is not None else (0, 0) for o in occ], dtype=np.int32)
    w, h = max(1, int(shapes[:, 0].max())), max(1, int(shapes[:, 1].max()))
    grid = np.zeros((len(scenes), h, w), dtype=np.uint8)
    origin = np.zeros((len(scenes), 2))
    res = np.ones(len(scenes))
    for b, o in enumerate(occ):
        if o is not None:
            grid[b, : o.grid.shape[0], : o.grid.shape[1]] = o.grid
            origin[b], res[b] = o.origin, o.resolution
    return grid, origin, res, shapes


class PreparedStep:
    """The navigator's per-step arrays and launches (see the module docstring)."""

    def __init__(self, nav):
        self.nav = nav
        cfg, B, model = nav.cfg, nav.B, nav.model
        self.B, self.cfg = B, cfg
        f64 = wp.float64
        robot = nav.robot
        # the coefficients the adaptation changes, and what the events set for the kernels to read
        self.coef = {k: HostMirror(wp.zeros(B, dtype=f64)) for k in ("beta", "lam", "mu", "port")}
        self.stage_index = HostMirror(wp.zeros(B, dtype=wp.int32))
        self.window = HostMirror(wp.zeros((B, 3), dtype=f64))
        self.n_known = HostMirror(wp.zeros(B, dtype=wp.int32))
        self.stage_exit = HostMirror(wp.array(np.full((B, 2), np.inf), dtype=wp.vec2d))
        self.stage_is_last = HostMirror(wp.zeros(B, dtype=wp.int32))
        self.truth = HostMirror(wp.array(np.tile([0.0, 0.0, -1.0], (B, cfg.max_obstacles, 1)), dtype=f64))
        self.active = HostMirror(nav.controls.active)
        grid, origin, res, shapes = _occupancy_stack(nav.scenes)
        self.occ = (wp.array(grid, dtype=wp.uint8), wp.array(origin, dtype=wp.vec2d), wp.array(res, dtype=f64),
                    wp.array(shapes, dtype=wp.vec2i))
        self.scene_goal = wp.array(nav._scene_goals, dtype=wp.vec2d)
        self.adapter = PreparedSecantAdapter(B, cfg.adaptation, dhat=nav.dhat, extent0=nav.extent0, s_min=robot.s_min,
                                             use_port=cfg.port)
        M = cfg.adaptation.max_active
        N = cfg.max_obstacles
        # per-step values
        self.center64 = wp.zeros(B, dtype=wp.vec2d)
        self.scale64, self.clr, self.dist, self.speed = (wp.zeros(B, dtype=f64) for _ in range(4))
        self.start_clear = wp.zeros(B, dtype=f64)        # the shape rollout's start: its sensed clearance
        self.shape_clear = wp.zeros(B, dtype=f64)
        self.m_target = wp.zeros(B, dtype=f64)
        self.active_ids = HostMirror(wp.array(np.full((B, M), -1, dtype=np.int64), dtype=wp.int64))
        self.vals = wp.zeros((B, M), dtype=f64)
        self.taken = wp.zeros((B, N), dtype=wp.int32)
        self.clear_sensed = wp.zeros(B, dtype=model.dtype)
        self.clear_true = wp.zeros(B, dtype=model.dtype)
        self.fresh_clear = wp.zeros(B, dtype=model.dtype)
        self.goal_force = wp.zeros(B, dtype=model.vec)
        # the E.3 bookkeeping
        self.steps = wp.zeros(B, dtype=wp.int32)
        self.history = wp.zeros((cfg.stuck_window + 1, B), dtype=wp.vec2d)
        self.counts = HostMirror(wp.zeros((B, 4), dtype=wp.int32))
        self.min_eta = HostMirror(wp.ones(B, dtype=f64))
        self.termination = HostMirror(wp.zeros(B, dtype=wp.int32))
        self.end_step = HostMirror(wp.zeros(B, dtype=wp.int32))
        self.flags = HostMirror(wp.zeros(B, dtype=wp.int32))
        self.log = HostMirror(wp.zeros((LOG_CHUNK, B, ko.LOG_COLUMNS), dtype=f64))
        self.log_mask = HostMirror(wp.zeros((LOG_CHUNK, B), dtype=wp.int32))
        self.host_hamiltonian = np.full((LOG_CHUNK, B), np.nan)   # filled by the navigator every energy_log_every
        self.host_frame_speed = np.full((LOG_CHUNK, B), np.nan)
        self.rows = 0        # steps written into the log chunk, and how many of them were read back
        self._flushed = 0
        # the robustness levels' velocity kick: drawn per robot from its own generator, LOG_CHUNK steps at once
        self.use_kick = cfg.velocity_noise > 0
        self.kicks = HostMirror(wp.zeros((LOG_CHUNK, B), dtype=wp.vec2d))
        # the shape policy pi_o (E.7): R_o = lambda E_obj + sum alpha b, no goal, dissipation or port;
        # its controls share the navigator's arrays, so nothing is written per step
        c = nav.controls
        zeros = ph.RingControls.constant(model, B, N, beta=0.0, mu=0.0)
        self.shape_controls = ph.RingControls(goal=c.goal, beta=zeros.beta, lam=c.lam, alpha=c.alpha,
                                              alpha_raster=c.alpha_raster, mu=zeros.mu, port=zeros.port, active=c.active)
        self.T_o = cfg.T_o
        self.shape_end = wp.zeros((cfg.T_o, B), dtype=model.dtype)
        self._shape = []
        # T_o = 1 (the default): the shape step starts from the physics step's own state with the same
        # barrier and shape weights, so it reuses that step's contact pass (physics.reusing_contact_launches)
        self.fused_shape = cfg.T_o == 1
        if self.fused_shape:
            self._shape_scratch = ph.StepScratch.sharing_contact(nav.sim.scratch, model, B)
            self._shape_state = ph.RingState.zeros(model, B)
            self._shape_numerical = wp.zeros(B, dtype=wp.int32)
        for st in nav.sim.buffers:
            fresh = ph.PreparedQuery.min_clearance(model, nav.world, st, out=self.fresh_clear)
            if self.fused_shape:
                launches = [wp.launch(**args, record_cmd=True) for args in ph.reusing_contact_launches(
                    model, nav.world, st, self.shape_controls, self._shape_scratch, self._shape_state,
                    self._shape_numerical)]
                end = ph.PreparedQuery.min_clearance(model, nav.world, self._shape_state, out=self.shape_end[0])
                self._shape.append((launches, [end], fresh))
            else:
                roll = ph.RingRollout(model, nav.world, self.shape_controls, cfg.T_o, initial=st)
                queries = [ph.PreparedQuery.min_clearance(model, nav.world, roll.states[i + 1], out=self.shape_end[i])
                           for i in range(cfg.T_o)]
                self._shape.append((roll, queries, fresh))
        self.prepare()

    # ------------------------------------------------------------------ preparing
    def prepare(self):
        """Record every launch on the arrays bound now (again after a table grew)."""
        nav, cfg, model = self.nav, self.cfg, self.nav.model
        f64 = wp.float64
        slot_ids, slot_circles, alpha_table = nav.slots.arrays
        stack, origin, res, shape = nav.free_clear.arrays
        ad = self.adapter
        self._table_version = nav.slots.table_version
        self._alpha_rows = ad.alpha_rows
        self._cmds = []
        bufs = nav.sim.buffers
        for p in (0, 1):
            start, end = bufs[p], bufs[1 - p]
            port = wp.launch(ko.port_input_kernel, dim=self.B, inputs=[self.coef["port"].dev, nav.controls.goal,
                             start.center, int(cfg.port)], outputs=[nav.controls.port], record_cmd=True)
            sensed = ph.PreparedQuery.min_clearance(model, nav.world, end, out=self.clear_sensed)
            true = ph.PreparedQuery.min_clearance(model, nav.truth, end, out=self.clear_true)
            goal = ph.PreparedQuery.goal_force(model, start, nav.controls, out=self.goal_force)
            observe = {shape: wp.launch(ko.step_observables_kernel, dim=self.B, inputs=[
                self.active.dev, end.center, end.p_center, end.scale, self.kicks.dev, self.steps, int(self.use_kick),
                f64(nav.robot.mass_center), self.clear_sensed, self.shape_end, self.start_clear, self.shape_clear,
                int(shape), self.scene_goal], outputs=[self.center64, self.scale64, self.clr, self.dist, self.speed],
                record_cmd=True) for shape in (0, 1)}   # shape: the shape rollout ran this step
            adapt = wp.launch(ka.navigator_adaptation_kernel, dim=self.B, inputs=[
                ad.params, *ad.structs, self.active.dev, self.center64, self.scale64, self.clr, self.dist, self.speed,
                self.scene_goal, slot_ids, slot_circles, alpha_table, f64(E2_DEFAULTS["alpha"]), stack, origin, res,
                shape, self.coef["beta"].dev, self.coef["lam"].dev, self.coef["mu"].dev, self.coef["port"].dev,
                self.taken, self.active_ids.dev, self.vals, self.m_target, nav.controls.beta, nav.controls.lam,
                nav.controls.mu, nav.controls.alpha], record_cmd=True) if cfg.adapt else None
            stuck_path = -1.0 if cfg.stuck_path is None else cfg.stuck_path
            outcome = wp.launch(ko.step_outcome_kernel, dim=self.B, inputs=[
                self.active.dev, self.steps, int(nav.t_max), int(cfg.log_every), int(cfg.through_contact),
                f64(cfg.goal_tolerance), int(cfg.stuck_window), f64(cfg.stuck_distance), f64(stuck_path),
                nav.sim.numerical, self.center64, self.scale64, end.theta, self.clr, self.dist, self.speed,
                self.clear_sensed, self.clear_true, nav.sim.scratch.eta, nav.sim.scratch.start_gap, self.truth.dev,
                *self.occ, self.stage_index.dev, self.window.dev, self.n_known.dev, self.coef["beta"].dev,
                self.coef["lam"].dev, self.coef["mu"].dev, self.coef["port"].dev, self.active_ids.dev, alpha_table,
                ad.residual, self.goal_force, nav.sim.scratch.f_center, int(not cfg.goal_per_sample),
                self.stage_exit.dev, self.stage_is_last.dev, f64(cfg.stage.advance), self.history, self.counts.dev,
                self.min_eta.dev, self.termination.dev, self.end_step.dev, self.flags.dev, self.log.dev,
                self.log_mask.dev], record_cmd=True)
            copy_start = wp.launch(ko.copy_clearance_kernel, dim=self.B, inputs=[self.fresh_clear],
                                   outputs=[self.start_clear], record_cmd=True)
            self._cmds.append(dict(port=port, sensed=sensed, true=true, goal=goal, observe=observe, adapt=adapt,
                                   outcome=outcome, copy_start=copy_start))
        self._graphs = {}   # captured after CAPTURE_AFTER uses (capture records, it does not run)
        self._uses = {}

    def refresh_if_grown(self):
        """After an event that may have grown a table (new obstacles): prepare the launches again."""
        nav = self.nav
        self.adapter.grow(nav.slots.alpha.shape[1] - 1)   # a row for every obstacle id the map may hold
        if nav.slots.table_version != self._table_version or self.adapter.alpha_rows != self._alpha_rows:
            self.prepare()

    # ------------------------------------------------------------------ host side of events
    @property
    def mirrors(self) -> list:
        return [*self.coef.values(), self.stage_index, self.window, self.n_known, self.stage_exit, self.stage_is_last,
                self.truth, self.active, self.active_ids]

    def pull(self):
        for m in self.mirrors:
            m.pull()
        self.nav.slots.pull()

    def push(self):
        for m in self.mirrors:
            m.push()
        self.nav.slots.push()
        self.nav.free_clear.push()

    def draw_kicks(self):
        """The next LOG_CHUNK steps' velocity kicks, drawn from each robot's own generator in the
        order single draws would come (one normal pair per robot and step)."""
        nav = self.nav
        k = np.stack([g.normal(0.0, self.cfg.velocity_noise, (LOG_CHUNK, 2)) for g in nav._vel_rng], axis=1)
        self.kicks.host[...] = k
        self.kicks.push()

    # ------------------------------------------------------------------ the step
    def _replay(self, key, record):
        """Run the launches of ``record()``: replayed one by one for the first CAPTURE_AFTER uses of
        ``key``, then captured once into a graph (``wp.capture_begin``, on the CPU too: Warp records
        the launches and memsets and replays them in C++) and the graph replayed from then on.
        Capturing costs about a millisecond per launch, the graph saves some 10 us per launch and
        step: a short run never pays for a capture it would not earn back."""
        graph = self._graphs.get(key)
        if graph is None:
            uses = self._uses.get(key, 0) + 1
            self._uses[key] = uses
            if uses < CAPTURE_AFTER:
                record()
                return
            device = self.nav.controls.goal.device
            wp.capture_begin(device=device)
            try:
                record()
            finally:
                graph = wp.capture_end(device=device)
            self._graphs[key] = graph
        wp.capture_launch(graph)

    def _record_policies(self, p: int, fresh: bool, shape: bool):
        cmds = self._cmds[p]
        cmds["port"].launch()
        if shape:
            rollout, queries, start = self._shape[p]
            if fresh:   # the world changed since the last step's clearance: measure the start again
                start.launch()
                cmds["copy_start"].launch()
            if not self.fused_shape:
                rollout.run()
                for q in queries:
                    q.launch()

    def _record_physics(self, p: int, shape: bool):
        cmds = self._cmds[p]
        self.nav.sim.replay(p)
        if shape and self.fused_shape:   # pi_o's step on the physics step's contact pass, then its clearance
            launches, queries, _ = self._shape[p]
            self._shape_scratch.f.psi.zero_()
            for cmd in launches:
                cmd.launch()
            queries[0].launch()
        cmds["sensed"].launch()
        cmds["true"].launch()
        cmds["goal"].launch()
        cmds["observe"][int(shape)].launch()

    def policies(self, t: int) -> int:
        """Port input and the shape policy's rollout (every T_o steps), from the current state;
        returns the current buffer's parity."""
        p = self.nav.sim.parity
        shape = t % self.T_o == 0
        fresh = shape and (t == 0 or t % self.cfg.T_y == 0)
        self._replay(("policies", p, fresh, shape), lambda: self._record_policies(p, fresh, shape))
        return p

    def physics(self, p: int, t: int):
        """The physics step, its clearances and goal force, and the observables."""
        if self.use_kick and t % LOG_CHUNK == 0:
            self.draw_kicks()
        shape = t % self.T_o == 0
        self._replay(("physics", p, shape), lambda: self._record_physics(p, shape))
        self.nav.sim.advance()

    def adapt(self, p: int):
        cmd = self._cmds[p]["adapt"]
        if cmd is not None:
            self._replay(("adapt", p), cmd.launch)

    def outcome(self, p: int):
        """The E.3 rules, the safety counts and the log row; returns the (B,) flags (host)."""
        self._replay(("outcome", p), self._cmds[p]["outcome"].launch)
        self.rows += 1
        self.flags.pull()
        return self.flags.host

    def endings(self, robots) -> list:
        """(termination, end step) of robots whose episode ended this step (flag 1)."""
        self.termination.pull()
        self.end_step.pull()
        return [(ENDINGS[int(self.termination.host[b]) - 1], int(self.end_step.host[b])) for b in robots]

    @property
    def chunk_full(self) -> bool:
        return self.rows - self._flushed == LOG_CHUNK

    def log_row(self) -> int:
        """The chunk row the last step wrote."""
        return (self.rows - 1) % LOG_CHUNK

    def flush(self, log: StepLog):
        """Append the chunk's unread rows to ``log`` (when the chunk is full, and at the end)."""
        n = self.rows - self._flushed
        if n == 0:
            return
        self._flushed = self.rows
        self.log.pull()
        self.log_mask.pull()
        rows = self.log.host[:n]
        values, col = {}, 0
        for name, width in ko.LOG_LAYOUT:
            values[name] = rows[:, :, col] if width == 1 else rows[:, :, col:col + width]
            col += width
        values["hamiltonian"] = self.host_hamiltonian[:n]
        values["frame_speed"] = self.host_frame_speed[:n]
        log.append_block(self.log_mask.host[:n] != 0, values)
        self.host_hamiltonian[:] = np.nan
        self.host_frame_speed[:] = np.nan

    def pull_safety(self):
        """Fetch the safety counts (once, before the records are built)."""
        self.counts.pull()
        self.min_eta.pull()

    def safety(self, b: int) -> dict:
        """Robot b's safety counts (``episode.SAFETY_FIELDS``) and its smallest step fraction, as of
        the last :meth:`pull_safety`."""
        rec = dict(zip(SAFETY_FIELDS, (int(c) for c in self.counts.host[b])))
        rec["min_step_fraction"] = float(self.min_eta.host[b])
        return rec
