"""``grlsnam/StageNav-v0``: one StageNav episode as a Gymnasium environment (a batch of one of
:class:`~grlsnam.envs.core.StageNavCore`).

Observation: a flat ``Box`` (``grlsnam.envs.observation``); action: a ``Box`` in [-1, 1]^k
(k = 2 for ``kin`` and ``dyn``, 5 for ``coeff``). ``info["episode_record"]`` holds the episode
record when an episode ends; ``info["termination"]`` its reason.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from ..errors import GrlsnamInputError
from .core import EnvConfig, ScenePool, StageNavCore
from .observation import OBS_CLIP


def make_spaces(core: StageNavCore):
    obs = spaces.Box(-OBS_CLIP, OBS_CLIP, shape=(core.obs_dim,), dtype=np.float32)
    act = spaces.Box(-1.0, 1.0, shape=(core.action_dim,), dtype=np.float32)
    return obs, act


def as_pool(scenes) -> ScenePool:
    """A ScenePool, a list of scenes, or None (train scenes 0-499)."""
    if isinstance(scenes, ScenePool):
        return scenes
    if scenes is None:
        return ScenePool.family_range("train", 0, 500)
    return ScenePool(list(scenes))


class StageNavEnv(gym.Env):
    metadata = {"render_modes": []}

    def __init__(self, scenes=None, control: str | None = None, config: EnvConfig | None = None,
                 method: str | None = None):
        super().__init__()
        if config is not None and control is not None and control != config.control:
            raise GrlsnamInputError("control", control, f"disagrees with the config's control {config.control!r}")
        cfg = config if config is not None else EnvConfig(control=control or "kin")
        self.pool = as_pool(scenes)
        self.core = StageNavCore(self.pool, cfg, batch=1, method=method)
        self.observation_space, self.action_space = make_spaces(self.core)
        self.render_mode = None

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        if seed is not None:
            self.core.seed(seed)
        options = options or {}
        obs = self.core.reset_slot(0, options.get("scene"), options.get("episode_seed"))
        return obs, {"scene": self.core.scenes[0].name}

    def step(self, action):
        obs, rew, term, trunc, recs = self.core.step(np.asarray(action)[None])
        info = {}
        if recs[0] is not None:
            info = {"termination": recs[0]["termination"], "episode_record": recs[0]}
        return obs[0], float(rew[0]), bool(term[0]), bool(trunc[0]), info


ENV_ID = "grlsnam/StageNav-v0"


def register() -> None:
    if ENV_ID not in gym.registry:
        gym.register(id=ENV_ID, entry_point="grlsnam.envs.stage_nav:StageNavEnv")
