"""StageNav as a Stable-Baselines3 ``VecEnv``: n episodes in lockstep through one
:class:`~grlsnam.envs.core.StageNavCore` (for ``coeff``, one batched Warp launch per physics step
for all of them), so training is not bound to one environment per process.

Follows SB3's conventions: an ended episode is reset at once, its last observation goes in
``info["terminal_observation"]``, a timeout sets ``info["TimeLimit.truncated"]``, and
``info["episode"] = {"r", "l", "t"}`` is the Monitor's summary (SB3 logs ep_rew_mean from it).
"""

from __future__ import annotations

import time

import numpy as np
from stable_baselines3.common.vec_env import VecEnv

from .core import EnvConfig, StageNavCore
from .stage_nav import as_pool, make_spaces


class StageNavVecEnv(VecEnv):
    def __init__(self, scenes=None, config: EnvConfig = EnvConfig(), n_envs: int = 8, seed: int = 0,
                 method: str | None = None, keep_records: bool = False):
        self.core = StageNavCore(as_pool(scenes), config, batch=n_envs, seed=seed, method=method)
        self.render_mode = None
        obs_space, act_space = make_spaces(self.core)
        super().__init__(n_envs, obs_space, act_space)
        self._actions = None
        self._ret = np.zeros(n_envs)
        self._len = np.zeros(n_envs, dtype=np.int64)
        self._t0 = time.time()
        self.keep_records = keep_records
        self.records: list[dict] = []   # finished episodes' records (keep_records=True)

    def reset(self):
        if self._seeds[0] is not None:   # VecEnv.seed(s): the batch restarts its draws from s
            self.core.seed(self._seeds[0])
        for b in range(self.num_envs):
            self.core.reset_slot(b)
        self._reset_seeds()
        self._ret[:] = 0.0
        self._len[:] = 0
        return self.core.observe_all()

    def step_async(self, actions):
        self._actions = np.asarray(actions)

    def step_wait(self):
        obs, rew, term, trunc, recs = self.core.step(self._actions)
        self._ret += rew
        self._len += 1
        dones = term | trunc
        infos = [{} for _ in range(self.num_envs)]
        for b in np.nonzero(dones)[0]:
            rec = recs[b]
            infos[b] = {"terminal_observation": obs[b].copy(), "TimeLimit.truncated": bool(trunc[b] and not term[b]),
                        "termination": rec["termination"], "is_success": rec["success"],
                        "episode": {"r": float(self._ret[b]), "l": int(self._len[b]), "t": time.time() - self._t0}}
            if self.keep_records:
                self.records.append(rec)
            self._ret[b], self._len[b] = 0.0, 0
            obs[b] = self.core.reset_slot(b)
        return obs, rew, dones, infos

    def close(self):
        pass

    def _indices(self, indices):
        if indices is None:
            return range(self.num_envs)
        return [indices] if isinstance(indices, int) else indices

    def get_attr(self, attr_name, indices=None):
        return [getattr(self, attr_name) for _ in self._indices(indices)]

    def set_attr(self, attr_name, value, indices=None):
        setattr(self, attr_name, value)

    def env_method(self, method_name, *method_args, indices=None, **method_kwargs):
        return [getattr(self, method_name)(*method_args, **method_kwargs) for _ in self._indices(indices)]

    def env_is_wrapped(self, wrapper_class, indices=None):
        return [False for _ in self._indices(indices)]
