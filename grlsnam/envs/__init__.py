"""The deep-RL environment (issue 12): ``grlsnam/StageNav-v0`` and its batched SB3 VecEnv."""

from .bodies import CONTROLS
from .core import EnvConfig, RewardWeights, ScenePool, StageNavCore
from .observation import observation_layout
from .stage_nav import ENV_ID, StageNavEnv, register

register()

__all__ = ["CONTROLS", "ENV_ID", "EnvConfig", "RewardWeights", "ScenePool", "StageNavCore", "StageNavEnv",
           "observation_layout", "register"]
