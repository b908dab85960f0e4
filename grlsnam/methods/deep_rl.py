"""The deep-RL baselines (paper §4): an SB3 policy ``{algo}-{control}`` on the StageNav
environment under the local loop's sensing (:mod:`grlsnam.baselines.deep_rl`); its one parameter
is the policy zip (default: the shipped one), whose bytes and record count in a job's digest."""

from __future__ import annotations

from ..jsonio import resolve_path
from .base import EpisodeSettings, Method
from ..errors import GrlsnamInputError


class DeepRLMethod(Method):
    report_sections = ("deep-rl",)

    def __init__(self, name: str, summary: str):
        self.name, self.summary = name, summary
        # what the viewers draw: the point robot's margin for the -point controls, else the disc
        self.robot = "point" if name.endswith("-point") else "disc"

    def check_params(self, params, where: str, base=None) -> dict:
        from ..baselines.deep_rl import load_policy

        if not isinstance(params, dict) or set(params) != {"checkpoint"} or not isinstance(params["checkpoint"], str):
            raise GrlsnamInputError(where, params, 'a deep-RL method takes {"checkpoint": "path/to/policy.zip"}')
        p = resolve_path(params["checkpoint"], base)
        load_policy(self.name, p)   # a bad policy file is bad input now, not an error in every episode
        return {"checkpoint": str(p)}

    def digest_files(self, params) -> dict:
        from ..baselines.deep_rl import checkpoint_path

        policy = checkpoint_path(self.name, (params or {}).get("checkpoint"))
        files = {"policy": policy}
        record = policy.with_suffix(".json")   # its environment settings live there
        if record.is_file():
            files["policy_record"] = record
        return files

    def run(self, scenes, seeds, settings: EpisodeSettings) -> list[dict]:
        from ..baselines.deep_rl import run_rl
        from ..navigation.local_loop import LocalConfig

        params = dict(settings.params or {})
        checkpoint = params.pop("checkpoint", None)
        if params:
            raise GrlsnamInputError("params", sorted(params), f"{self.name} takes only 'checkpoint'")
        cfg = LocalConfig(t_max=settings.t_max, noise=settings.noise)
        return [run_rl(self.name, scene, seed, cfg, checkpoint) for scene, seed in zip(scenes, seeds)]
