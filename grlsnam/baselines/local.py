"""The shared loop of the local reactive baselines: the same sensing window (ring extent + the
robot's d_hat, GRL-SNAM's starting margin, every T_y steps; settings in
:mod:`grlsnam.navigation.local_loop`), the same stage manager and waypoints
as GRL-SNAM (planned for the method's rigid disc of radius r_rest), the same termination rules
(E.3) and episode record.

A controller maps (position, velocity, waypoint, sensed world) to a velocity command; the loop
saturates it (|v| <= v_max, |dv| <= a_max dt) and integrates the disc.

``robot="point"`` is the authors' baseline robot: a point whose controller and plans keep a
``point_margin`` (0.105 m) safety margin; it collides when the point itself touches an obstacle,
and its clearances are the point's (centre to surface). The sensing window is the disc's either
way (identical sensing).
"""

from __future__ import annotations

import numpy as np

from ..navigation.adaptation import AdaptationConfig
from ..navigation.episode import default_t_max, is_stuck, summarize, termination_reason
from ..navigation.local_loop import LocalConfig, saturate
from ..navigation.sensing import BeliefMap
from ..navigation.stages import StageManager
from ..world.scene import Scene
from .sensed_world import SensedWorld, true_clearance


class Controller:
    """Interface of a local method."""

    name = "abstract"

    stage = None

    def reset(self, scene: Scene, body_radius: float, a_max: float = np.inf):
        """A new episode: the body radius the controller keeps clear, and the loop's acceleration
        limit (what its commands can reach in one step)."""
        self.body = body_radius
        self.a_max = a_max

    def control(self, x, v, waypoint, goal, world: SensedWorld, dt: float):  # pragma: no cover
        raise NotImplementedError


def run_local(scene: Scene, controller: Controller, cfg: LocalConfig = LocalConfig(), seed: int = 0,
              method: str | None = None) -> dict:
    """One episode of ``controller`` in the shared loop; the record names ``method`` (default: the
    controller's name; its ``-point`` variant passes its own)."""
    r = scene.robot
    dt = r.dt
    point = cfg.robot == "point"
    body = cfg.point_margin if point else r.rest_radius   # what the controller and the plans keep clear
    hit_radius = 0.0 if point else r.rest_radius          # what must not touch an obstacle
    belief = BeliefMap(scene, cfg.noise, np.random.default_rng([seed, 7]))
    world = SensedWorld(belief)
    stages = StageManager(belief, scene.goal, body, body, cfg.stage)
    controller.reset(scene, body, cfg.a_max)
    straight = float(np.linalg.norm(scene.goal - scene.start))
    t_max = cfg.t_max or default_t_max(straight, dt, AdaptationConfig().v_min)  # the navigator's rule
    x = scene.start.astype(np.float64).copy()
    v = np.zeros(2)
    traj, clear, info_log = [x.copy()], [], []
    wp = scene.goal.copy()
    termination, steps = "timeout", t_max
    for t in range(t_max):
        if t % cfg.T_y == 0:
            belief.sense(x, r.rest_radius + r.dhat, robot=(x, max(body, hit_radius)))
        st, changed = stages.update(x, allow_replan=(t % cfg.T_f == 0))
        if changed or t % cfg.T_f == 0:
            wp = stages.waypoint(x, cfg.stage.lookahead)
        controller.stage = st  # the current stage frame (the potential field repels from its bounds)
        u, info = controller.control(x, v, wp, st.exit, world, dt)
        u = np.asarray(u, dtype=np.float64)
        if not np.all(np.isfinite(u)):
            termination, steps = "numerical", t + 1
            break
        v = saturate(v, u, dt, cfg.a_max, cfg.v_max)
        x = x + v * dt
        traj.append(x.copy())
        c = float(true_clearance(scene, x, hit_radius)[0])
        clear.append(c)
        info_log.append(info)
        stuck = t + 1 > cfg.stuck_window and is_stuck(traj[-1 - cfg.stuck_window:], cfg.stuck_distance, cfg.stuck_path)
        reason = str(termination_reason(False, c < 0, np.linalg.norm(x - scene.goal) < cfg.goal_tolerance, stuck, False))
        if reason:   # (a non-finite command ended it above; the loop's end is the timeout)
            termination, steps = reason, t + 1
            break
    return summarize(scene, method or controller.name, traj, clear, termination, steps, dt, belief.mapping_ratio(),
                     min_scale=1.0, stages=len(stages.history), replans=stages.replans,
                     known_obstacles=int(len(belief.known)),
                     sensed_true_obstacles=belief.sensed_true_obstacles().tolist(), controller_log=info_log)
