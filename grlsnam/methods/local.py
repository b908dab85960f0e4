"""The local reactive baselines (potential field, CBF, DWA; paper G.2) in the shared loop of
:mod:`grlsnam.baselines.local`, as the ring's rigid disc or (``robot="point"``) as the authors'
point robot; their parameters are the fields of the controller's dataclass."""

from __future__ import annotations

import dataclasses

from ..errors import GrlsnamInputError, is_int, is_number
from .base import EpisodeSettings, Method


class LocalMethod(Method):
    def __init__(self, name: str, controller, summary: str, robot: str = "disc"):
        self.name, self.controller, self.summary, self.robot = name, controller, summary, robot

    def check_params(self, params, where: str, base=None) -> dict:
        """A controller's parameters (the fields of its dataclass, e.g. for a sweep), each a finite number."""
        if not isinstance(params, dict):
            raise GrlsnamInputError(where, params, "must be an object of controller parameters")
        cls = self.controller
        kinds = {f.name: f.type for f in dataclasses.fields(cls) if f.name != "name"}
        for k, v in params.items():
            if k not in kinds:
                raise GrlsnamInputError(f"{where}.{k}", v, f"unknown parameter of {cls.__name__}; choose from {sorted(kinds)}")
            integer = kinds[k] in (int, "int")
            if not is_number(v) or (integer and not is_int(v)):
                raise GrlsnamInputError(f"{where}.{k}", v, "must be a finite " + ("integer" if integer else "number"))
        return dict(params)

    def run(self, scenes, seeds, settings: EpisodeSettings) -> list[dict]:
        from ..baselines.local import run_local
        from ..navigation.local_loop import LocalConfig

        cfg = LocalConfig(t_max=settings.t_max, noise=settings.noise, robot=self.robot)
        out = []
        for scene, seed in zip(scenes, seeds):
            out.append(run_local(scene, self.controller(**(settings.params or {})), cfg, seed, method=self.name))
        return out
