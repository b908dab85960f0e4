"""The GRL-SNAM navigator: Algorithm 3, batched over B episodes in lockstep.

Per step t (the Python loop runs over time only; robots advance through the same Warp launches):
  1. every T_y: sensor policy pi_y adapts its window and senses; E <- E u dE; active set C_t     (lines 5-7)
  2. stage manager: exit of the current stage on the *sensed* map (re-plans on map changes)
  3. every T_f: frame policy pi_f (velocities); every T_o: shape policy pi_o (clearances)         (lines 9-12)
  4. meta-policy proposal at each stage start and for obstacles entering C_t                      (lines 13-15)
  5. port-Hamiltonian symplectic Euler of the full ring state under the surrogate Hamiltonian     (lines 16-20)
  6. observables y_t, secant Gauss-Newton update of zeta and the port correction                  (lines 21-32)
  7. termination (E.3): success, collision with a *true* obstacle, timeout, stuck, numerical
     (``through_contact``: a contact is counted and the run goes on, the paper's Table 6 way).
Finished episodes are masked out (``active = 0``: their state is frozen in the kernels).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field, replace

import numpy as np
from tqdm import tqdm

from .. import physics as ph
from .adaptation import AdaptationConfig
from .episode import GOAL_TOLERANCE, STUCK_DISTANCE, STUCK_PATH, STUCK_WINDOW, T_F, T_Y, StepLog, default_t_max, summarize
from ..errors import GrlsnamInputError, require_ints, require_numbers
from .meta_policy import ConstantMetaPolicy, MetaPolicy, state_tokens
from .obstacle_slots import ObstacleSlots
from .policies import PolicyQuery, SensorConfig, SensorPolicy, frame_policy
from .prepared_step import LOG_CHUNK, PreparedStep
from ..world.scene import Scene, grid_sdf
from .sensing import BeliefMap, MapUncertainty, SensingNoise
from .stages import ClearanceStack, StageConfig, StageManager

WALL_RESOLUTION = 0.05


@dataclass(frozen=True)
class NavigatorConfig:
    T_y: int = T_Y
    T_f: int = T_F
    T_o: int = 1
    t_max: int | None = None            # None: max(2000, 3 * straight distance / (v_min * tau))
    goal_tolerance: float = GOAL_TOLERANCE
    stuck_window: int = STUCK_WINDOW
    stuck_distance: float = STUCK_DISTANCE
    stuck_path: float | None = STUCK_PATH  # and a path shorter than this in the window (None: net displacement only)
    physics_margin: float = 0.4         # obstacles within dhat + margin of the ring enter the physics
    max_obstacles: int = 48
    alpha_raster: float = 1.5
    adapt: bool = True                  # ablation: adaptation off
    port: bool = True                   # ablation: port off
    deform: bool = True                 # ablation: rigid ring
    sensor_adapt: bool = True           # ablation: fixed sensor window
    waypoints: bool = True              # ablation (False): the stage exit itself is the goal, no waypoints
    goal_per_sample: bool = False       # Algorithm 1 line 9's form: the goal force on every sample, not the centre
    through_contact: bool = False       # the paper's Table 6 way: a contact is counted, the run goes on
    frame_rollout: bool = False         # also run pi_f's T_f-step rollout every T_f steps, for the log's
                                        # frame_speed (QoI_f) only: it never changes an episode
    log_every: int = 1
    ring_log_every: int = 10
    energy_log_every: int = 5
    adaptation: AdaptationConfig = field(default_factory=AdaptationConfig)
    sensor: SensorConfig = field(default_factory=SensorConfig)
    stage: StageConfig = field(default_factory=StageConfig)
    noise: SensingNoise = field(default_factory=SensingNoise)
    mapping: MapUncertainty = field(default_factory=MapUncertainty)  # how the noisy map is kept
    velocity_noise: float = 0.0         # robustness: Gaussian velocity perturbation (m/s) after every step

    def __post_init__(self):
        require_ints(self, "navigator", ("T_y", "T_f", "T_o", "stuck_window", "max_obstacles", "log_every",
                                         "ring_log_every", "energy_log_every"))
        require_numbers(self, "navigator", ("velocity_noise",))
        optional = [n for n in ("stuck_path",) if getattr(self, n) is not None]   # None: the default rule
        require_numbers(self, "navigator", ("goal_tolerance", "stuck_distance", *optional), positive=True)
        if self.t_max is not None:
            require_ints(self, "navigator", ("t_max",))


def walls_grid(bounds, resolution: float, pad: int = 2):
    """A boolean grid over the bounds plus ``pad`` cells of wall on every side; returns (grid, origin)."""
    w = int(round((bounds[2] - bounds[0]) / resolution)) + 2 * pad
    h = int(round((bounds[3] - bounds[1]) / resolution)) + 2 * pad
    grid = np.zeros((h, w), dtype=bool)
    grid[:pad], grid[-pad:], grid[:, :pad], grid[:, -pad:] = True, True, True, True
    return grid, np.array([bounds[0] - pad * resolution, bounds[1] - pad * resolution])


def _raster_with_walls(scene: Scene, cells: np.ndarray | None):
    """(grid, origin, resolution) of the world walls, plus ``cells`` (occupied cells of the scene raster)."""
    if scene.occupancy is None:
        g, o = walls_grid(scene.bounds, WALL_RESOLUTION)
        return g, o, WALL_RESOLUTION
    occ = scene.occupancy
    g, o = walls_grid(occ.extent, occ.resolution)
    if cells is not None:
        g[2:-2, 2:-2] |= cells
    return g, o, occ.resolution


def sensed_raster(scene: Scene, belief):
    """(sdf, origin, resolution) of a raster scene's walls plus the cells its belief map has sensed
    occupied (the physics' raster of the sensed world)."""
    g, o, res = _raster_with_walls(scene, belief.known_raster.grid)
    return grid_sdf(g, res), o, res


def world_raster(scene: Scene, true_map: bool):
    """(sdf, origin, resolution) of the scene's walls, plus its true raster obstacles if ``true_map``
    (the truth world of collision checks; the sensed world starts from the walls alone)."""
    cells = scene.occupancy.grid if (true_map and scene.occupancy is not None) else None
    g, o, res = _raster_with_walls(scene, cells)
    return grid_sdf(g, res), o, res


@dataclass
class _Loop:
    """What one run carries from step to step in Python (the rest lives on the navigator and in
    its prepared step's arrays)."""

    t: int
    done: np.ndarray
    termination: list
    end_step: np.ndarray
    log: StepLog
    rings: list
    heading: np.ndarray          # the sensor's heading, set every T_y
    frame_v: np.ndarray          # pi_f's velocities (frame_rollout only)

    @classmethod
    def start(cls, batch: int) -> "_Loop":
        return cls(0, np.zeros(batch, dtype=bool), [None] * batch, np.zeros(batch, dtype=int), StepLog(batch),
                   [[] for _ in range(batch)], np.zeros((batch, 2)), np.zeros((batch, 2)))


class Navigator:
    """B episodes of Algorithm 3 in lockstep. Every scene must use the same robot parameters."""

    def __init__(self, scenes: list[Scene], config: NavigatorConfig = NavigatorConfig(),
                 meta_policy: MetaPolicy | None = None, seeds=None):
        if not scenes:
            raise GrlsnamInputError("scenes", scenes, "need at least one scene")
        robot = scenes[0].robot
        for s in scenes:
            if s.robot != robot:
                raise GrlsnamInputError("robot", s.name, "all scenes of one batch must share robot parameters")
        # the adaptation's boxes for the configured sensing noise (AdaptationConfig.under_noise)
        self.cfg = cfg = replace(config, adaptation=config.adaptation.under_noise(config.noise.position_sigma))
        if not cfg.deform:  # rigid ring: scale pinned to 1, shape offsets frozen by a huge mass
            robot = replace(robot, s_min=1.0, s_max=1.0, mass_shape=1e9)
        self.scenes = scenes
        self.B = B = len(scenes)
        self.seeds = list(seeds) if seeds is not None else list(range(B))
        self.meta = meta_policy or ConstantMetaPolicy()
        self.model = model = ph.RingModel(robot, goal_per_sample=cfg.goal_per_sample)
        self.robot = robot
        N = cfg.max_obstacles
        self.extent0 = robot.rest_radius * robot.shrink
        # d_hat: the barrier's activation distance, the active set's reach and the sensor's first margin
        self.dhat = robot.dhat

        # sensed world (physics) and true world (collision checks); raster slot: walls (+ raster)
        sensed_r = [world_raster(s, true_map=False) for s in scenes]
        true_r = [world_raster(s, true_map=True) for s in scenes]
        empty = [np.zeros((N, 3))] * B
        self.world = ph.RingWorld.build(model, empty, sensed_r, list(range(B)))
        self.truth = ph.RingWorld.build(model, empty, true_r, list(range(B)))
        self.world.obs_count.zero_()
        self.truth.obs_count.zero_()
        self._scene_goals = np.array([s.goal for s in scenes], dtype=np.float64)
        self.controls = ph.RingControls.constant(model, B, N, goal=self._scene_goals)
        self.controls.alpha_raster.assign(np.full(B, cfg.alpha_raster))
        self.sim = ph.RingSimulator(model, self.world, self.controls)
        # a scene may start the ring squeezed (Scene.start_scale; a rigid ring's scale stays 1)
        self.sim.state.assign(center=np.array([s.start for s in scenes]),
                              scale=np.clip([s.start_scale for s in scenes], robot.s_min, robot.s_max))
        self.sensor = SensorPolicy(B, cfg.sensor, adapt=cfg.sensor_adapt, dhat=self.dhat)
        self.frame = frame_policy(model, self.world, cfg.T_f) if cfg.frame_rollout else None
        self.beliefs = [BeliefMap(s, cfg.noise, np.random.default_rng([seed, 7]), cfg.mapping)
                        for s, seed in zip(scenes, self.seeds)]
        self._vel_rng = [np.random.default_rng([seed, 11]) for seed in self.seeds]
        self.stages = [StageManager(bm, s.goal, robot.rest_radius, robot.r_min, cfg.stage)
                       for bm, s in zip(self.beliefs, scenes)]
        self.free_clear = ClearanceStack(self.stages)
        self.slots = ObstacleSlots(B, N)   # the physics slots and the alpha table (obstacle_slots)
        self._energy_scratch = ph.StepScratch.zeros(model, B)   # physics.energies' buffers (the log's H)
        straight = np.array([np.linalg.norm(s.goal - s.start) for s in scenes])
        self.t_max = cfg.t_max or default_t_max(straight.max(), robot.dt, cfg.adaptation.v_min)
        self.timing = {"sensing": 0.0, "stages": 0.0, "policies": 0.0, "physics": 0.0, "adaptation": 0.0,
                       "bookkeeping": 0.0}
        # the step between events as prepared launches (prepared_step); what Python reads and writes
        # at events are the host copies of its arrays (on the CPU the arrays' own memory)
        self.step = PreparedStep(self)
        self._ran = False
        st = self.step
        self.beta, self.lam, self.mu, self.port = (st.coef[k].host for k in ("beta", "lam", "mu", "port"))
        self.stage_exit = st.stage_exit.host         # current stage exits (inf: no stage yet)
        self.stage_is_last = st.stage_is_last.host
        self.stage_index = st.stage_index.host
        self.n_known = st.n_known.host
        self.window = st.window.host                 # centre x, y and half-size of the sensor window
        self.active_ids = st.active_ids.host         # the active set I_t (ids, -1 padded)

    # ------------------------------------------------------------------ helpers
    def _ring_extent(self, scale):
        return scale * self.extent0

    def _refresh_physics_obstacles(self, b: int, center: np.ndarray, extent: float):
        """Known circles within d_hat + margin of the ring go into robot b's physics slots."""
        bm = self.beliefs[b]
        reach = extent + self.dhat + self.cfg.physics_margin
        ids = np.asarray(bm.near(center, reach, self.cfg.max_obstacles), dtype=np.int64)
        circles = bm.known[ids] if len(ids) else np.zeros((0, 3))
        self.slots.fill(b, ids, circles, len(bm.known))   # alpha: proposed after the stage update
        return circles

    def _propose_alpha(self, center: np.ndarray):
        """alpha for the physics-set obstacles that have none yet (Algorithm 3 line 15), asked after
        the stage update so that the goal token is the *current* stage exit, as in training; the
        proposal sees every circle in the physics, as the training dataset does."""
        slots = self.slots
        for b in sorted(slots.pending):
            ids = slots.filled(b)
            is_new = np.isnan(slots.alpha[b, ids])
            if is_new.any():
                tok = self.tokens(b, center[b], slots.filled_circles(b))
                alpha = tok.circle_alpha(self.meta.propose(tok).clipped().alpha, len(ids))
                slots.alpha[b, ids[is_new]] = alpha[is_new]
        slots.pending.clear()
        self._write_alpha()

    def tokens(self, b: int, center: np.ndarray, circles: np.ndarray):
        """Robot b's E.8 tokens for the meta-policy (the builder the training dataset uses too):
        the stage exit as goal (the scene goal before the first stage), the real shape summary,
        the world walls and the configured sensing noise level."""
        st = self.sim.state
        goal = self.stage_exit[b] if np.all(np.isfinite(self.stage_exit[b])) else self.scenes[b].goal
        return state_tokens(center, st.p_center.numpy()[b], st.scale.numpy()[b], st.psi.numpy()[b],
                            self.robot.mass_center, goal, circles, bounds=self.scenes[b].bounds,
                            noise_sigma=self.cfg.noise.position_sigma)

    def clearance_target(self, centers: np.ndarray) -> np.ndarray:
        """m_target (B,): the clearance the sensed passage allows the smallest ring, floored at
        m_floor (the adaptation caps m_safe by it): the known map's free clearance here, and on the
        way into the goal no more than the goal's own, c(x_g) + max(0, d - arrive_distance) at a
        distance d from it (ours: a goal next to an obstacle would otherwise keep asking for a
        margin it cannot give, and the barrier holds the ring off the goal). Far from the goal, or
        with a goal in the open (c(x_g) >= m_safe + s_min r), this is the local clearance alone."""
        goals = self._scene_goals
        ahead = self.free_clear.lookup(goals) + np.maximum(
            0.0, np.linalg.norm(centers - goals, axis=1) - self.cfg.adaptation.arrive_distance)
        free = np.minimum(self.free_clear.lookup(centers), ahead)
        return np.maximum(self.cfg.adaptation.m_floor, free - self.robot.s_min * self.extent0)

    def _write_world(self, circles_per_robot, world: ph.RingWorld):
        N = self.cfg.max_obstacles
        c = np.zeros((self.B, N, 2))
        r = np.ones((self.B, N))
        n = np.zeros(self.B, dtype=np.int32)
        for b, circ in enumerate(circles_per_robot):
            k = min(len(circ), N)
            c[b, :k], r[b, :k], n[b] = circ[:k, :2], circ[:k, 2], k
        ph.write(world.obs_center, c)
        ph.write(world.obs_radius, r)
        ph.write(world.obs_count, n)
        padded = np.concatenate([c, np.where(np.arange(N)[None, :] < n[:, None], r, -1.0)[..., None]], axis=2)
        return padded  # (B, N, 3); padding has radius -1 (never "inside")

    def _write_alpha(self):
        ph.write(self.controls.alpha, self.slots.slot_alpha())

    def _truth_circles(self, b, center, radius):
        circ = self.scenes[b].obstacles
        if not len(circ):
            return circ
        d = np.linalg.norm(circ[:, :2] - center, axis=1) - circ[:, 2]
        idx = np.argsort(d)[: self.cfg.max_obstacles]
        idx = idx[d[idx] <= radius]
        return circ[idx]

    # ------------------------------------------------------------------ one episode batch
    def run(self, progress: bool = False, on_step=None, desc: str = "navigate") -> list[dict]:
        """Run to termination: Algorithm 3's phases per step, sense -> stages -> policies ->
        integrate -> adapt -> terminate (timed in ``self.timing``). Sensing and the stage manager
        are events in Python; the rest is the prepared step's launches (prepared_step).
        ``on_step(t, navigator, active)``, if given, is called after every step's integration and
        adaptation (the training dataset records states and weights there). The progress bar
        (``desc``) counts one episode's steps, or a batch's ended episodes (its total known from the
        start: a step limit that the batch ends before would make it jump)."""
        if self._ran:
            raise RuntimeError("Navigator.run: a navigator runs its batch once (its state, counters and log "
                               "continue from the end); make a new Navigator")
        self._ran = True
        loop = _Loop.start(self.B)
        batch = self.B > 1
        bar = tqdm(total=self.B if batch else self.t_max, desc=desc, unit="episode" if batch else "step",
                   disable=not progress)
        step, cfg = self.step, self.cfg
        near_exit = np.zeros(self.B, dtype=bool)
        clock = time.perf_counter
        timing = self.timing
        while loop.t < self.t_max and not loop.done.all():
            t = loop.t
            active = ~loop.done
            t0 = clock()
            sensing = t % cfg.T_y == 0
            visit = np.nonzero(active)[0] if t % cfg.T_f == 0 else np.nonzero(active & near_exit)[0]
            if sensing or len(visit) or self.slots.pending:
                step.pull()
                st = self.sim.state
                center = st.center.numpy().astype(np.float64)
                if sensing:
                    self._sense(loop, active, center, self._ring_extent(st.scale.numpy().astype(np.float64)))
                t1 = clock()
                timing["sensing"] += t1 - t0
                self._plan_stages(t, visit, center, sensing)
                step.push()
                step.refresh_if_grown()
                t0 = clock()
                timing["stages"] += t0 - t1
            p = step.policies(t)
            if self.frame is not None and t % cfg.T_f == 0:
                loop.frame_v = self._frame_velocities(active)
            t1 = clock()
            timing["policies"] += t1 - t0
            step.physics(p, t)
            if (t % cfg.energy_log_every) == 0:   # H of the state the step reached, under the weights it ran with
                step.host_hamiltonian[step.rows % LOG_CHUNK] = ph.energies(
                    self.model, self.world, self.sim.state, self.controls, self._energy_scratch)["hamiltonian"]
            t0 = clock()
            timing["physics"] += t0 - t1
            step.adapt(p)
            t1 = clock()
            timing["adaptation"] += t1 - t0
            if self.frame is not None:
                step.host_frame_speed[step.rows % LOG_CHUNK] = np.linalg.norm(loop.frame_v, axis=1)
            flags = step.outcome(p)
            loop.t += 1
            ended = np.nonzero(flags & 1)[0]
            near_exit = (flags & 2) != 0
            if len(ended):
                for b, (reason, end) in zip(ended, step.endings(ended)):
                    loop.termination[b], loop.end_step[b] = reason, end
                loop.done[ended] = True
                step.active.host[ended] = 0
                step.active.push()
            if (loop.t - 1) % cfg.ring_log_every == 0 or len(ended):
                outline = ph.batch_ring_samples(self.model, self.sim.state)
                ring_now = (loop.t - 1) % cfg.ring_log_every == 0
                for b in (np.nonzero(active)[0] if ring_now else ended):
                    loop.rings[b].append({"t": loop.t, "points": outline[b].tolist()})
            if step.chunk_full:
                step.flush(loop.log)
            timing["bookkeeping"] += clock() - t1
            if on_step is not None:
                step.pull()
                on_step(loop.t, self, active)
            if batch:
                bar.update(int(loop.done.sum()) - bar.n)
                bar.set_postfix_str(f"step {loop.t}", refresh=False)
            else:
                bar.update(1)
        step.flush(loop.log)
        step.pull_safety()
        for b in range(self.B):
            if loop.termination[b] is None:
                loop.termination[b], loop.end_step[b] = "timeout", loop.t
        if batch:
            bar.update(self.B - bar.n)   # the timeouts
        else:   # an episode that ends early ends its bar at 100 %: the total becomes the steps taken
            bar.total = loop.t
        counts = {k: loop.termination.count(k) for k in dict.fromkeys(loop.termination)}
        bar.set_postfix_str(", ".join(f"{k}: {v}" if self.B > 1 else k for k, v in counts.items()), refresh=True)
        bar.close()
        return [self._episode(b, loop.termination[b], int(loop.end_step[b]), loop.log.episode(b), loop.rings[b],
                              step.safety(b))
                for b in range(self.B)]

    def _sense(self, loop, active, center, extent):
        """1. Every T_y: the sensor policy pi_y picks each robot's window, the belief map adds what
        it sees, and the physics and truth worlds are rewritten (Algorithm 3 lines 5-7)."""
        cfg, B = self.cfg, self.B
        goal_now = self.controls.goal.numpy()
        for b in range(B):
            d = goal_now[b] - center[b]
            loop.heading[b] = d / max(np.linalg.norm(d), 1e-9)
        known = [self.beliefs[b].known[self.beliefs[b].near(center[b], 3.0)] if self.beliefs[b].tree is not None
                 else np.zeros((0, 3)) for b in range(B)]
        free = [self.stages[b].stage.path[:8:2] if self.stages[b].stage is not None else np.zeros((0, 2))
                for b in range(B)]
        resp = self.sensor.query(center, loop.heading, extent, known, free, cfg.T_y)
        y = resp.qoi["y"]
        phys, truth = [], []
        # with noise, the map keeps its estimates off the ring's own body (MapUncertainty)
        body = ph.batch_ring_samples(self.model, self.sim.state) if cfg.noise.active else None
        for b in range(B):
            if active[b]:
                half = extent[b] + y[b, 0]
                wc = center[b] + loop.heading[b] * y[b, 1]
                self.window[b] = [wc[0], wc[1], half]
                v0 = self.beliefs[b].version
                robot = (center[b], extent[b]) if body is None else (center[b], extent[b], body[b])
                self.beliefs[b].sense(wc, half, robot=robot)
                if self.scenes[b].occupancy is not None and self.beliefs[b].version != v0:
                    sdf = sensed_raster(self.scenes[b], self.beliefs[b])[0]
                    slot = self.world.sdf[b]  # robot b's raster only, not the whole stack
                    grid = slot.numpy()
                    grid[: sdf.shape[0], : sdf.shape[1]] = sdf
                    ph.write(slot, grid)   # on the CPU grid is the slot's own view: nothing is copied twice
            phys.append(self._refresh_physics_obstacles(b, center[b], extent[b]))
            truth.append(self._truth_circles(b, center[b], extent[b] + 2.0))
        self._write_world(phys, self.world)
        self.step.truth.host[...] = self._write_world(truth, self.truth)
        self.n_known[:] = [len(bm.known) for bm in self.beliefs]

    def _plan_stages(self, t, visit, center, sensed: bool):
        """2. The stage manager's exit and waypoint on the sensed map for the robots in ``visit``
        (every active robot at a re-plan check, else those at their stage exit), the meta-policy's
        proposal at each stage start and for obstacles entering the physics (lines 13-15), and the
        controls the physics reads."""
        cfg = self.cfg
        goals = self.controls.goal.numpy().astype(np.float64)
        for b in visit:
            prev = self.stages[b].stage.index if self.stages[b].stage is not None else -1
            stage, changed = self.stages[b].update(center[b], allow_replan=(t % cfg.T_f == 0))
            if changed or t % cfg.T_f == 0:  # the waypoint moves 0.6 m ahead; refresh it every T_f
                goals[b] = self.stages[b].waypoint(center[b], cfg.stage.lookahead) if cfg.waypoints else stage.exit
            self.stage_index[b] = stage.index
            self.stage_exit[b], self.stage_is_last[b] = stage.exit, stage.is_last
            self.free_clear.refresh(b)
            if stage.index != prev:
                prop = self.meta.propose(self.tokens(b, center[b], self.slots.filled_circles(b))).clipped()
                self.beta[b], self.lam[b], self.mu[b], self.port[b] = prop.beta, prop.lam, prop.mu, prop.port
        if sensed or self.slots.pending:  # sensing rewrote the slots: alpha follows them
            self._propose_alpha(center)
        ph.write(self.controls.goal, goals)
        ph.write(self.controls.beta, self.beta)
        ph.write(self.controls.lam, self.lam)
        ph.write(self.controls.mu, self.mu)

    def _frame_velocities(self, active):
        """pi_f's T_f-step rollout from the current state (``frame_rollout``: the log's
        frame_speed only, it never changes an episode)."""
        cfg, B = self.cfg, self.B
        terms = dict(goal=self.controls.goal.numpy().astype(np.float64), beta=self.beta, lam=self.lam,
                     alpha=self.controls.alpha.numpy(), alpha_raster=np.full(B, cfg.alpha_raster), mu=self.mu,
                     port=self.controls.port.numpy().astype(np.float64), active=active.astype(np.int32))
        return self.frame.query(PolicyQuery(terms, self.sim.state, cfg.T_f)).qoi["velocities"]

    def _episode(self, b, termination, steps, log, rings, safety) -> dict:
        scene = self.scenes[b]
        traj = np.vstack([scene.start, np.array(log["center"]).reshape(-1, 2)])
        bm = self.beliefs[b]
        return summarize(
            scene, "grlsnam", traj, log["clearance_true"], termination, steps, self.robot.dt, bm.mapping_ratio(),
            contact=log["contact"],
            meta_policy=self.meta.name, seed=int(self.seeds[b]),
            min_scale=float(np.min(log["scale"])) if log["scale"] else 1.0,
            # steps in the barrier's continuation regime (true clearance below d_c = barrier_dc * d_hat)
            barrier_violations=int(np.sum(np.asarray(log["clearance_true"]) < self.robot.barrier_dc * self.robot.dhat)),
            stages=len(self.stages[b].history), replans=self.stages[b].replans,
            known_obstacles=int(len(bm.known)), sensed_true_obstacles=bm.sensed_true_obstacles().tolist(),
            **safety,
            config={"adapt": self.cfg.adapt, "port": self.cfg.port, "deform": self.cfg.deform,
                    "sensor_adapt": self.cfg.sensor_adapt, "through_contact": self.cfg.through_contact,
                    "waypoints": self.cfg.waypoints, "goal_per_sample": self.cfg.goal_per_sample,
                    "goal_tolerance": self.cfg.goal_tolerance,
                    "t_max": self.t_max, "mu_box": list(self.cfg.adaptation.mu_box),
                    "alpha_box": list(self.cfg.adaptation.alpha_box)},
            log=log, rings=rings,
            stage_frames=[{"index": s.index, "corners": s.corners.tolist(), "exit": s.exit.tolist(),
                           "feasible": s.feasible, "tentative": s.tentative} for s in self.stages[b].history],
        )


def navigate(scenes, config: NavigatorConfig = NavigatorConfig(), meta_policy=None, seeds=None, progress=False,
             desc: str = "navigate"):
    """Run Algorithm 3 on a list of scenes (one batch); returns one episode dict per scene
    (``progress``: a bar labelled ``desc``)."""
    return Navigator(list(scenes), config, meta_policy, seeds).run(progress, desc=desc)
