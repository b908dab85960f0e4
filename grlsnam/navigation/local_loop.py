"""The loop every method but GRL-SNAM runs under identical sensing (paper G.2): its settings
(``LocalConfig``: sensing and replanning periods, speed and acceleration caps, termination rules
E.3, sensing noise, the robot kind) and its command saturation. The local reactive baselines
(:mod:`grlsnam.baselines.local`) and the deep-RL environments (:mod:`grlsnam.envs`) share them.
The sensing window reaches the robot's d_hat beyond the body (``RingParams.dhat``, its one home:
GRL-SNAM's starting margin h_0 too)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import GrlsnamInputError, require_numbers
from .adaptation import AdaptationConfig
from .episode import GOAL_TOLERANCE, STUCK_DISTANCE, STUCK_PATH, STUCK_WINDOW, T_F, T_Y
from .sensing import SensingNoise
from .stages import StageConfig


@dataclass(frozen=True)
class LocalConfig:
    T_y: int = T_Y
    T_f: int = T_F
    v_max: float = AdaptationConfig.v_max  # the navigator's speed cap (never outrun the sensor)
    a_max: float = 2.0
    goal_tolerance: float = GOAL_TOLERANCE
    stuck_window: int = STUCK_WINDOW
    stuck_distance: float = STUCK_DISTANCE
    stuck_path: float | None = STUCK_PATH
    t_max: int | None = None
    stage: StageConfig = StageConfig()
    noise: SensingNoise = SensingNoise()
    robot: str = "disc"          # "disc": a rigid disc of r_rest; "point": the authors' point robot
    point_margin: float = 0.105  # m, the point robot's safety margin

    def __post_init__(self):
        if self.robot not in ("disc", "point"):
            raise GrlsnamInputError("local.robot", self.robot, "must be 'disc' or 'point'")
        require_numbers(self, "local", ("v_max", "a_max", "goal_tolerance", "stuck_distance", "point_margin"),
                        positive=True)


def _norm(a):
    """|a| of one vector, or of each row (np.linalg.norm's two forms differ in the last bit: each
    caller keeps the one its episodes were made with)."""
    return np.linalg.norm(a) if a.ndim == 1 else np.linalg.norm(a, axis=-1, keepdims=True)


def saturate(v, u, dt: float, a_max: float, v_max: float):
    """The command saturation of the local loop (and of the deep-RL ``kin`` disc): v moves towards
    u by at most a_max dt, then |v| <= v_max (one (2,) vector or rows of a (B, 2) array)."""
    dv = u - v
    dv = dv * np.minimum(1.0, a_max * dt / np.maximum(_norm(dv), 1e-12))
    v = v + dv
    return v * np.minimum(1.0, v_max / np.maximum(_norm(v), 1e-12))
