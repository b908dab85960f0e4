"""The shared loop of the local reactive baselines: the same sensing window (ring extent + 0.5 m
margin, every T_y steps), the same stage manager and waypoints as GRL-SNAM (planned for the
method's rigid disc of radius r_rest), the same termination rules (E.3) and episode record.

A controller maps (position, velocity, waypoint, sensed world) to a velocity command; the loop
saturates it (|v| <= v_max, |dv| <= a_max dt) and integrates the disc.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..episode import summarize
from ..scene import Scene
from ..sensing import BeliefMap, SensingNoise
from ..stages import StageConfig, StageManager
from .sensed_world import SensedWorld, true_clearance


@dataclass(frozen=True)
class LocalConfig:
    T_y: int = 10
    T_f: int = 5
    window_margin: float = 0.5
    v_max: float = 0.8
    a_max: float = 2.0
    goal_tolerance: float = 0.05
    stuck_window: int = 50
    stuck_distance: float = 0.01
    t_max: int | None = None
    stage: StageConfig = StageConfig()
    noise: SensingNoise = SensingNoise()


class Controller:
    """Interface of a local method."""

    name = "abstract"

    stage = None

    def reset(self, scene: Scene, body_radius: float):
        self.body = body_radius

    def control(self, x, v, waypoint, goal, world: SensedWorld, dt: float):  # pragma: no cover
        raise NotImplementedError


def run_local(scene: Scene, controller: Controller, cfg: LocalConfig = LocalConfig(), seed: int = 0) -> dict:
    r = scene.robot
    dt = r.dt
    body = r.rest_radius
    belief = BeliefMap(scene, cfg.noise, np.random.default_rng([seed, 7]))
    world = SensedWorld(belief)
    stages = StageManager(belief, scene.goal, r.rest_radius, body, cfg.stage)
    controller.reset(scene, body)
    straight = float(np.linalg.norm(scene.goal - scene.start))
    t_max = cfg.t_max or int(max(2000, np.ceil(3 * straight / (0.3 * dt))))
    x = scene.start.astype(np.float64).copy()
    v = np.zeros(2)
    traj, clear, info_log = [x.copy()], [], []
    wp = scene.goal.copy()
    termination, steps = "timeout", t_max
    for t in range(t_max):
        if t % cfg.T_y == 0:
            belief.sense(x, body + cfg.window_margin, robot=(x, body))
        st, changed = stages.update(x, allow_replan=(t % cfg.T_f == 0))
        if changed or t % cfg.T_f == 0:
            wp = stages.waypoint(x, cfg.stage.lookahead)
        controller.stage = st  # the current stage frame (the potential field repels from its bounds)
        u, info = controller.control(x, v, wp, st.exit, world, dt)
        u = np.asarray(u, dtype=np.float64)
        if not np.all(np.isfinite(u)):
            termination, steps = "numerical", t + 1
            break
        dv = u - v
        n = np.linalg.norm(dv)
        if n > cfg.a_max * dt:
            dv *= cfg.a_max * dt / n
        v = v + dv
        sp = np.linalg.norm(v)
        if sp > cfg.v_max:
            v *= cfg.v_max / sp
        x = x + v * dt
        traj.append(x.copy())
        c = float(true_clearance(scene, x, body)[0])
        clear.append(c)
        info_log.append(info)
        if c < 0:
            termination, steps = "collision", t + 1
            break
        if np.linalg.norm(x - scene.goal) < cfg.goal_tolerance:
            termination, steps = "success", t + 1
            break
        if t + 1 > cfg.stuck_window and np.linalg.norm(traj[-1] - traj[-1 - cfg.stuck_window]) < cfg.stuck_distance:
            termination, steps = "stuck", t + 1
            break
    return summarize(scene, controller.name, traj, clear, termination, steps, dt, belief.mapping_ratio(),
                     min_scale=1.0, stages=len(stages.history), replans=stages.replans,
                     known_obstacles=int(len(belief.known)),
                     sensed_true_obstacles=belief.sensed_true_obstacles().tolist(), controller_log=info_log)
