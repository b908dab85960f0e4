"""Deep-RL baselines (paper §4): PPO, SAC (Stable-Baselines3) and TRPO (sb3-contrib) policies on
the StageNav environment, in the three control parameterisations ``kin``, ``dyn`` and ``coeff``, and
``kin``/``dyn`` again on the authors' point robot (``kin-point``, ``dyn-point``: the paper's
velocity- and force-controlled point mass, :mod:`grlsnam.envs.bodies`).

A method is ``{algo}-{control}`` (``ppo-kin`` ... ``sac-coeff``, ``ppo-kin-point`` ...); its policy is an SB3 zip with a
JSON record beside it (the environment settings it was trained with, its training run). The
shipped ones are ``grlsnam/checkpoints/rl/{method}.zip``; ``grlsnam train-rl`` makes new ones.
An episode runs the deterministic policy on one scene under the local baselines' LocalConfig
(the same sensing, noise and termination as every other method).
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np

from .. import jsonio
from ..errors import GrlsnamInputError
from ..navigation.local_loop import LocalConfig
from ..navigation.stages import StageConfig

# the stage planner the shipped agents were trained and are evaluated with (its passage margin of
# 5 cm, the default until the paper-protocol work): a policy meets the environment it learned in,
# and `grlsnam train-rl` reproduces the shipped agents' records
RL_STAGE = StageConfig(margin=0.05)

ALGOS = ("ppo", "trpo", "sac")
CONTROLS = ("kin", "dyn", "coeff", "kin-point", "dyn-point")   # grlsnam.envs.bodies.BODIES' keys (a test checks)
RL_METHODS = tuple(f"{a}-{c}" for a in ALGOS for c in CONTROLS)
CHECKPOINT_DIR = Path(__file__).resolve().parent.parent / "checkpoints" / "rl"
ENV_FIELDS = ("control", "action_repeat", "max_tokens", "token_radius", "max_obstacles", "physics_margin")


def algo_class(algo: str):
    """The SB3 class of ``algo`` (imported on first use: SB3 is only needed for these methods)."""
    if algo == "ppo":
        from stable_baselines3 import PPO

        return PPO
    if algo == "sac":
        from stable_baselines3 import SAC

        return SAC
    if algo == "trpo":
        from sb3_contrib import TRPO

        return TRPO
    raise GrlsnamInputError("--algo", algo, f"unknown algorithm; choose from {list(ALGOS)}")


def split_method(name: str) -> tuple[str, str]:
    if name not in RL_METHODS:
        raise GrlsnamInputError("--method", name, f"not a deep-RL method; choose from {list(RL_METHODS)}")
    algo, control = name.split("-", 1)
    return algo, control


def checkpoint_path(name: str, checkpoint=None) -> Path:
    """The policy zip of method ``name``: ``checkpoint`` if given, else the shipped one."""
    algo, control = split_method(name)
    path = Path(checkpoint) if checkpoint else CHECKPOINT_DIR / f"{name}.zip"
    if not path.is_file():
        hint = "" if checkpoint else f"; train one with: grlsnam train-rl --algo {algo} --control {control} " \
                                     f"--out DIR, then pass --rl-checkpoint DIR/best.zip"
        raise GrlsnamInputError("checkpoint", str(path), "no such policy file" + hint)
    return path


def policy_record(path: Path) -> dict:
    """The JSON record beside a policy zip (its environment settings and training run), or {}."""
    rec_path = path.with_suffix(".json")
    rec = jsonio.read(rec_path, "checkpoint record") if rec_path.is_file() else {}
    return rec if isinstance(rec, dict) else {}


def training_summary(rec: dict) -> dict:
    """What an episode record carries of its policy's training: env-steps, wall time, best evaluation."""
    return {"timesteps": rec.get("timesteps"), "wall_s": rec.get("wall_s"), "best": rec.get("best"),
            "sample_efficiency": rec.get("sample_efficiency")}


_CACHE: dict = {}
# an attribute only the other on-policy algorithm saves (PPO and TRPO share ActorCriticPolicy)
FOREIGN_ATTRIBUTE = {"ppo": "cg_max_steps", "trpo": "clip_range"}


def load_policy(name: str, checkpoint=None):
    """(SB3 model, env settings, training summary) of method ``name``, cached per file."""
    path = checkpoint_path(name, checkpoint)
    rec_path = path.with_suffix(".json")
    stamp = lambda p: (p.stat().st_mtime_ns, p.stat().st_size) if p.is_file() else None  # noqa: E731
    key = (name, str(path.resolve()), stamp(path), stamp(rec_path))   # the checks depend on the method too
    if key not in _CACHE:
        algo, control = split_method(name)
        rec = policy_record(path)
        settings = {k: v for k, v in rec.get("env", {}).items() if k in ENV_FIELDS}
        if settings.get("control", control) != control:
            raise GrlsnamInputError("checkpoint", str(path), f"was trained with control {settings['control']!r}, "
                                                             f"not {control!r}")
        if rec.get("algo", algo) != algo:
            raise GrlsnamInputError("checkpoint", str(path), f"was trained with {str(rec['algo']).upper()}, "
                                                             f"not {algo.upper()}")
        cls = algo_class(algo)
        try:
            model = cls.load(str(path), device="cpu")
        except (ValueError, KeyError, OSError, RuntimeError, TypeError, AttributeError) as exc:
            raise GrlsnamInputError("checkpoint", str(path), f"not a {algo.upper()} policy zip ({type(exc).__name__})") from None
        # a zip without its record: SB3 loads another algorithm's too (its saved attributes come along)
        foreign = FOREIGN_ATTRIBUTE.get(algo)
        if not isinstance(model.policy, cls.policy_aliases["MlpPolicy"]) or (foreign and hasattr(model, foreign)):
            raise GrlsnamInputError("checkpoint", str(path), f"holds another algorithm's {type(model.policy).__name__}, "
                                                             f"not a {algo.upper()} policy")
        from ..envs.bodies import BODIES

        want = BODIES[control].action_dim
        if model.action_space.shape != (want,):
            raise GrlsnamInputError("checkpoint", str(path), f"acts in {model.action_space.shape[0]} dimensions, a "
                                                             f"{control} policy in {want}")
        _CACHE[key] = (model, {**settings, "control": control}, training_summary(rec))
    return _CACHE[key]


def rollout_policy(model, scenes, config, seeds, method: str) -> list[dict]:
    """Episode records of an SB3 ``model`` (deterministic) on ``scenes``, side by side in one batch
    (``config``: the environment's EnvConfig; ``seeds[b]``: episode b's sensing seed)."""
    from ..envs.core import ScenePool, StageNavCore

    core = StageNavCore(ScenePool(list(scenes)), config, batch=len(scenes), method=method)
    for b, (scene, seed) in enumerate(zip(scenes, seeds)):
        core.reset_slot(b, scene, seed=int(seed))
    obs = core.observe_all()
    records: list[dict | None] = [None] * len(scenes)
    while core.live.any():
        action, _ = model.predict(obs, deterministic=True)
        obs, _, _, _, recs = core.step(np.asarray(action, dtype=np.float64).reshape(len(scenes), -1))
        for b, rec in enumerate(recs):
            if rec is not None:
                records[b] = rec
    return records


class RLCoeffMetaPolicy:
    """A ``coeff`` policy asked as a meta-policy (Table 2's short-rollout benchmark): the tokens
    become its observation (the goal token, the stage exit, as both waypoint and goal) and its
    action the proposal (beta, lambda, one alpha for every obstacle, mu, u_f)."""

    def __init__(self, name: str, checkpoint=None):
        algo, control = split_method(name)
        if control != "coeff":
            raise GrlsnamInputError("--method", name, "only a coeff policy proposes coefficients")
        from ..envs.core import EnvConfig

        self.model, settings, _ = load_policy(name, checkpoint)
        self.max_tokens = EnvConfig(**settings).max_tokens   # the observation it was trained on
        self.name = name

    def propose(self, tokens):
        from ..envs.bodies import coefficients_from_action
        from ..envs.observation import flat_observation
        from ..navigation.meta_policy import Proposal

        obs = flat_observation(tokens, tokens.goal, self.max_tokens).astype(np.float32)
        action, _ = self.model.predict(obs[None], deterministic=True)
        c = coefficients_from_action(np.asarray(action, dtype=np.float64).reshape(-1))
        return Proposal(float(c["beta"]), float(c["lam"]), np.full(len(tokens.obstacles), float(c["alpha"])),
                        float(c["mu"]), float(c["port"]))


def run_rl(name: str, scene, seed: int = 0, local_config: LocalConfig = LocalConfig(), checkpoint=None) -> dict:
    """One episode of deep-RL method ``name`` on ``scene`` (deterministic policy); the robot is the
    control's body (``local_config.robot`` does not apply: ``-point`` controls are the point robot)."""
    from ..envs.core import EnvConfig

    model, settings, training = load_policy(name, checkpoint)
    cfg = EnvConfig(local=replace(local_config, robot="disc", stage=RL_STAGE), **settings)
    rec = rollout_policy(model, [scene], cfg, [seed], name)[0]
    rec["training"] = training
    return rec
