"""Every method by name, with one entry point: ``run_method(name, scene, ...) -> episode dict``."""

from __future__ import annotations

from ..errors import GrlsnamInputError
from ..scene import Scene
from .astar import run_astar
from .cbf import CBFController
from .dwa import DWAController
from .local import LocalConfig, run_local
from .potential_field import PotentialField

METHODS = ("grlsnam", "rigid-astar", "deform-astar", "potential-field", "cbf", "dwa")


def run_method(name: str, scene: Scene, seed: int = 0, navigator_config=None, local_config: LocalConfig = LocalConfig(),
               meta_policy=None) -> dict:
    if name not in METHODS:
        raise GrlsnamInputError("--method", name, f"unknown method; choose from {list(METHODS)}")
    if name == "grlsnam":
        from ..navigator import NavigatorConfig, navigate

        return navigate([scene], navigator_config or NavigatorConfig(), meta_policy, seeds=[seed])[0]
    if name == "rigid-astar":
        return run_astar(scene, rigid=True)
    if name == "deform-astar":
        return run_astar(scene, rigid=False)
    controller = {"potential-field": PotentialField, "cbf": CBFController, "dwa": DWAController}[name]()
    return run_local(scene, controller, local_config, seed)
