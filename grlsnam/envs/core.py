"""StageNav: B navigation episodes in lockstep for the deep-RL baselines, built from the navigator's
and the local baselines' own pieces - the same belief map and sensing window (ring extent + 0.5 m,
every T_y steps), the same online stage manager and waypoints, the same termination rules (E.3:
success, collision with the *true* map, timeout, stuck, numerical) and the same episode record.

One action holds for ``action_repeat`` physics steps (T_f = 5 by default, the frame policy's
period). An episode that ends inside a decision stops there; the caller resets it. The
smoothness term sees the action clipped to its box [-1, 1] (the physics bounds a larger command
itself). A non-finite action never reaches the physics: it ends its episode as ``numerical``.

Reward per decision (the same for every algorithm; weights in :class:`RewardWeights`):
  r = w_progress * (d_goal before - after) / (v_max tau k)     goal progress, ~1 at full speed
    + w_waypoint * mean_k (v . unit(waypoint - x)) / v_max      following the stage waypoint
    - w_smooth * |a_t - a_{t-1}|^2                              smoothness
    - w_collision [collision]  + w_success [success]            terminal terms
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..navigation.adaptation import AdaptationConfig
from ..navigation.local_loop import LocalConfig
from ..navigation.episode import default_t_max, is_stuck, summarize, termination_reason
from ..errors import GrlsnamInputError, is_int, require_ints, require_numbers
from ..world.scene import Scene
from ..navigation.sensing import BeliefMap
from ..navigation.stages import StageManager
from .bodies import BODIES, COEFF_NAMES, CONTROLS, POINT_BODIES, DampedPoint, KinematicDisc, KinematicPoint, PointMass, \
    RingBody
from .observation import obs_dim, observation


@dataclass(frozen=True)
class RewardWeights:
    progress: float = 1.0
    waypoint: float = 0.5
    smooth: float = 0.05
    collision: float = 10.0
    success: float = 10.0

    def __post_init__(self):
        require_numbers(self, "reward", ("progress", "waypoint", "smooth", "collision", "success"))


@dataclass(frozen=True)
class EnvConfig:
    control: str = "kin"
    action_repeat: int = 5          # physics steps per action (the frame policy's T_f)
    local: LocalConfig = field(default_factory=LocalConfig)   # sensing, stages, saturation, termination
    max_tokens: int = 16            # obstacle tokens in the observation (walls first, then nearest circles)
    token_radius: float = 3.0       # m: sensed circles within this of the robot become tokens
    max_obstacles: int = 48         # coeff: physics slots, as the navigator
    physics_margin: float = 0.4     # coeff: circles within d_hat + this of the ring enter the physics
    reward: RewardWeights = field(default_factory=RewardWeights)

    def __post_init__(self):
        if self.control not in CONTROLS:
            raise GrlsnamInputError("control", self.control, f"unknown control; choose from {list(CONTROLS)}")
        require_ints(self, "env", ("action_repeat", "max_tokens", "max_obstacles"))
        require_numbers(self, "env", ("token_radius", "physics_margin"), positive=True)


def scene_list(scenes) -> list[Scene]:
    """``scenes`` as a list of :class:`Scene`: each item a Scene or the path (str or Path) of a JSON
    scene file (``grlsnam.world.scene.load_scene``); one Scene or path alone is a list of one. Bad
    input is a one-line error naming ``scenes`` or ``scenes[i]``."""
    from ..world.scene import load_scene

    if isinstance(scenes, (Scene, str, os.PathLike)):
        scenes = [scenes]
    try:
        items = list(scenes)
    except TypeError:
        raise GrlsnamInputError("scenes", scenes, "must be a list of Scene objects or JSON scene paths") from None
    if not items:
        raise GrlsnamInputError("scenes", items, "is empty: give at least one scene")
    out = []
    for i, item in enumerate(items):
        where = f"scenes[{i}]"
        if isinstance(item, (str, os.PathLike)):
            path = Path(item)
            if not path.is_file():
                raise GrlsnamInputError(where, str(item), "is a folder, not a scene file" if path.is_dir()
                                        else "no such scene file")
            try:
                item = load_scene(path)
            except GrlsnamInputError as exc:   # the scene file's own error, under the list entry's name
                raise GrlsnamInputError(where, exc.value, f"{path}: {exc.field}: {exc.reason}") from None
        elif not isinstance(item, Scene):
            raise GrlsnamInputError(where, item, "must be a Scene or the path of a JSON scene file")
        if out and item.robot != out[0].robot:
            raise GrlsnamInputError(where, item.name, "all scenes of one environment must share robot parameters "
                                                      f"(scenes[0] {out[0].name!r} has others)")
        out.append(item)
    return out


class ScenePool:
    """Where episodes come from: a fixed list of scenes (``ScenePool(scenes)``, drawn in turn; each a
    :class:`Scene` or a JSON scene path, :func:`scene_list`) or scenes ``start .. start + n - 1`` of
    a family (``ScenePool.family``, drawn at random, made on first use)."""

    def __init__(self, scenes: list[Scene] | None = None, family: str | None = None, start: int = 0,
                 n: int | None = None):
        if scenes is None and family is None:
            raise GrlsnamInputError("scenes", None, "give a list of scenes or a family")
        if scenes is not None:
            scenes = scene_list(scenes)
        self.scenes, self.family, self.start = scenes, family, start
        self.n = len(scenes) if scenes is not None else n
        if not self.n or self.n < 1:
            raise GrlsnamInputError("scenes", self.n, "need at least one scene")
        self._cache: dict[int, Scene] = {}
        self._next = 0

    @classmethod
    def family_range(cls, family: str, start: int, n: int) -> "ScenePool":
        return cls(family=family, start=start, n=n)

    def get(self, i: int) -> Scene:
        if self.scenes is not None:
            return self.scenes[i]
        if i not in self._cache:
            from ..world.families import family_scenes

            self._cache[i] = family_scenes(self.family, 1, start=self.start + i)[0]
        return self._cache[i]

    def rewind(self):
        """A fixed list starts again from its first scene (a seeded reset repeats its episodes)."""
        self._next = 0

    def draw(self, rng: np.random.Generator) -> Scene:
        if self.scenes is not None:
            i = self._next % self.n
            self._next += 1
        else:
            i = int(rng.integers(self.n))
        return self.get(i)

    @property
    def robot(self):
        return self.get(0).robot


class StageNavCore:
    """B episodes stepped together; ``step(actions)`` -> (obs, reward, terminated, truncated, records)
    where ``records[b]`` is the episode record (:func:`grlsnam.navigation.episode.summarize`) of an episode that
    ended in this step, else None. Ended slots stay frozen until :meth:`reset_slot`."""

    def __init__(self, pool: ScenePool, config: EnvConfig = EnvConfig(), batch: int = 1, seed: int = 0,
                 method: str | None = None):
        if not is_int(batch) or batch < 1:
            raise GrlsnamInputError("n_envs", batch, "must be an integer >= 1")
        self.pool, self.cfg, self.B = pool, config, batch
        self.method = method or f"rl-{config.control}"
        self.robot = robot = pool.robot
        loc = config.local
        cls = BODIES[config.control]
        if cls is RingBody:
            self.body = RingBody(robot, batch, config.max_obstacles, config.physics_margin)
        elif issubclass(cls, POINT_BODIES):
            self.body = cls(robot, batch, loc.v_max, loc.a_max, point_margin=loc.point_margin)
        else:
            self.body = cls(robot, batch, loc.v_max, loc.a_max)
        self.action_dim = self.body.action_dim
        self.obs_dim = obs_dim(config.max_tokens)
        self.rng = np.random.default_rng([seed, 23])
        self.scenes: list[Scene | None] = [None] * batch
        self.live = np.zeros(batch, dtype=bool)
        self.t = np.zeros(batch, dtype=np.int64)
        self.t_max = np.zeros(batch, dtype=np.int64)
        self.waypoint = np.zeros((batch, 2))
        self.prev_action = np.zeros((batch, self.action_dim))
        self.beliefs: list[BeliefMap | None] = [None] * batch
        self.stages: list[StageManager | None] = [None] * batch
        self._traj = [[] for _ in range(batch)]
        self._clear = [[] for _ in range(batch)]
        self._contact = [[] for _ in range(batch)]
        self._min_scale = np.ones(batch)
        self._coeff_sum = np.zeros((batch, self.action_dim))   # coeff: the coefficients set, summed per decision
        self._decisions = np.zeros(batch, dtype=np.int64)
        self.seeds = np.zeros(batch, dtype=np.int64)

    def seed(self, seed: int):
        """Restart the episode-seed and scene draws: the same seed gives the same episodes."""
        self.rng = np.random.default_rng([int(seed), 23])
        self.pool.rewind()

    # ------------------------------------------------------------------ episodes
    def reset_slot(self, b: int, scene: Scene | None = None, seed: int | None = None) -> np.ndarray:
        """Start a new episode in slot b (the next scene of the pool unless given); its observation."""
        scene = scene if scene is not None else self.pool.draw(self.rng)
        if scene.robot != self.robot:
            raise GrlsnamInputError("robot", scene.name, "all scenes of one environment must share robot parameters")
        seed = int(self.rng.integers(2**31)) if seed is None else int(seed)
        loc = self.cfg.local
        self.scenes[b], self.seeds[b] = scene, seed
        self.beliefs[b] = BeliefMap(scene, loc.noise, np.random.default_rng([seed, 7]))
        r = self.robot
        if isinstance(self.body, RingBody):
            r_plan, r_min = r.rest_radius, r.r_min
        else:   # a rigid disc (or a point with its margin) cannot shrink
            r_plan = r_min = self.body.plan_radius
        self.stages[b] = StageManager(self.beliefs[b], scene.goal, r_plan, r_min, loc.stage)
        straight = float(np.linalg.norm(scene.goal - scene.start))
        self.t_max[b] = loc.t_max or default_t_max(straight, r.dt, AdaptationConfig().v_min)
        self.t[b] = 0
        self.body.reset(b, scene)
        self.prev_action[b] = 0.0
        self._traj[b] = [scene.start.astype(np.float64).copy()]
        self._clear[b], self._contact[b] = [], []
        self._min_scale[b] = 1.0
        self._coeff_sum[b], self._decisions[b] = 0.0, 0
        self.live[b] = True
        self._prepare(b, self.body.x[b])
        return self.observe(b)

    def _prepare(self, b: int, x: np.ndarray):
        """Before step t of slot b: sense every T_y, stage update (re-plans every T_f), waypoint."""
        loc, t = self.cfg.local, int(self.t[b])
        belief = self.beliefs[b]
        if t % loc.T_y == 0:
            ext = float(self.body.extent()[b])
            belief.sense(x, ext + self.robot.dhat, robot=(x, float(self.body.clear_radius()[b])))
            self.body.set_obstacles(b, belief)
        _, changed = self.stages[b].update(x, allow_replan=(t % loc.T_f == 0))
        if changed or t % loc.T_f == 0:
            self.waypoint[b] = self.stages[b].waypoint(x, loc.stage.lookahead)

    def observe(self, b: int) -> np.ndarray:
        return self.observe_all([b])[0]

    def observe_all(self, slots=None) -> np.ndarray:
        """Observations (len(slots), obs_dim) of the given slots (all by default), reading the
        bodies' state once."""
        slots = range(self.B) if slots is None else slots
        x, v = self.body.x, self.body.v
        scale, psi_rms = self.body.shape()
        return np.stack([observation(self.beliefs[b], x[b], v[b], scale[b], psi_rms[b], self.waypoint[b],
                                     self.scenes[b].goal, self.cfg.max_tokens, self.cfg.token_radius,
                                     self.cfg.local.noise.position_sigma) for b in slots]).astype(np.float32)

    # ------------------------------------------------------------------ one decision
    def step(self, actions):
        cfg, loc, B = self.cfg, self.cfg.local, self.B
        actions = np.asarray(actions, dtype=np.float64)
        if actions.size != B * self.action_dim:
            raise ValueError(f"actions: {B} x {self.action_dim} values expected (one action per episode), "
                             f"got shape {actions.shape}")
        if any(s is None for s in self.scenes):
            raise RuntimeError("StageNav: reset an episode before stepping it")
        actions = actions.reshape(B, self.action_dim)
        started = self.live.copy()   # ended slots stay frozen (zero reward, no record) until reset
        live = started.copy()
        goals = np.array([s.goal for s in self.scenes])
        reward = np.zeros(B)
        terminated = np.zeros(B, dtype=bool)
        truncated = np.zeros(B, dtype=bool)
        records: list[dict | None] = [None] * B
        termination = [None] * B
        finite = np.all(np.isfinite(actions), axis=1)
        self.body.set_action(np.where(finite[:, None], actions, 0.0), live)
        if isinstance(self.body, RingBody):
            self._coeff_sum[live] += np.column_stack([self.body.coeff[n] for n in COEFF_NAMES])[live]
        self._decisions[live] += 1
        k = cfg.action_repeat
        step_len = loc.v_max * self.robot.dt * k
        for _ in range(k):
            x0 = self.body.x.copy()
            d0 = np.linalg.norm(x0 - goals, axis=1)
            self.body.set_waypoints(self.waypoint, live)
            self.body.substep(live)
            x = self.body.x
            v = self.body.v
            d = np.linalg.norm(x - goals, axis=1)
            w = self.waypoint - x0
            w_hat = w / np.maximum(np.linalg.norm(w, axis=1, keepdims=True), 1e-9)
            gain = cfg.reward.progress * (d0 - d) / step_len + cfg.reward.waypoint * np.sum(v * w_hat, axis=1) / (loc.v_max * k)
            reward += np.where(live, np.nan_to_num(gain), 0.0)
            clear, contact = self.body.true_clearance(self.scenes, live)
            numerical = self.body.numerical() | ~finite
            scale, _ = self.body.shape()
            for b in np.nonzero(live)[0]:
                self.t[b] += 1
                t = int(self.t[b])
                self._traj[b].append(x[b].copy())
                self._clear[b].append(float(clear[b]) if np.isfinite(clear[b]) else -1.0)
                self._contact[b].append(float(contact[b]))
                self._min_scale[b] = min(self._min_scale[b], float(scale[b]))
                stuck = t > loc.stuck_window and is_stuck(np.array(self._traj[b][-1 - loc.stuck_window:]),
                                                          loc.stuck_distance, loc.stuck_path)
                reason = str(termination_reason(numerical[b], contact[b], d[b] < loc.goal_tolerance, stuck,
                                                t >= self.t_max[b])) or None
                if reason is None:
                    self._prepare(b, x[b])
                    continue
                termination[b] = reason
                live[b] = False
            if not live.any():
                break
        # the smoothness of the action within its box (the policy's range); the physics bounds a
        # command outside it in its own way (kin and dyn by its magnitude, coeff per component)
        boxed = np.clip(actions, -1.0, 1.0)
        smooth = np.sum((boxed - self.prev_action) ** 2, axis=1)
        reward -= cfg.reward.smooth * np.where(finite & started, smooth, 0.0)
        self.prev_action = np.where((finite & started)[:, None], boxed, self.prev_action)
        for b, reason in enumerate(termination):
            if reason is None:
                continue
            reward[b] += cfg.reward.success * (reason == "success") - cfg.reward.collision * (reason == "collision")
            terminated[b] = reason != "timeout"
            truncated[b] = reason == "timeout"
            records[b] = self.record(b, reason)
            self.live[b] = False
        return self.observe_all(), reward.astype(np.float32), terminated, truncated, records

    def record(self, b: int, termination: str) -> dict:
        """The episode record of slot b (the fields every method writes)."""
        bm, st = self.beliefs[b], self.stages[b]
        extra = {}
        if isinstance(self.body, RingBody):   # the mean coefficients the policy set over the episode
            mean = self._coeff_sum[b] / max(int(self._decisions[b]), 1)
            extra["coefficients"] = {n: float(v) for n, v in zip(COEFF_NAMES, mean)}
        return summarize(self.scenes[b], self.method, self._traj[b], self._clear[b], termination, int(self.t[b]),
                         self.robot.dt, bm.mapping_ratio(), contact=self._contact[b], seed=int(self.seeds[b]),
                         min_scale=float(self._min_scale[b]), stages=len(st.history), replans=st.replans,
                         known_obstacles=int(len(bm.known)), sensed_true_obstacles=bm.sensed_true_obstacles().tolist(),
                         control=self.cfg.control, decisions=int(self._decisions[b]), **extra)


__all__ = ["EnvConfig", "RewardWeights", "ScenePool", "scene_list", "StageNavCore", "KinematicDisc", "PointMass",
           "KinematicPoint", "DampedPoint", "RingBody"]
