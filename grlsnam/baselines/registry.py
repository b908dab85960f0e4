"""Every method by name, with one entry point: ``run_method(name, scene, ...) -> episode dict``."""

from __future__ import annotations

from dataclasses import replace

from ..errors import GrlsnamInputError
from ..world.scene import Scene
from .astar import run_astar
from .cbf import CBFController
from .deep_rl import RL_METHODS, run_rl
from .dwa import DWAController
from .local import LocalConfig, run_local
from .potential_field import PotentialField

LOCAL_CONTROLLERS = {"potential-field": PotentialField, "cbf": CBFController, "dwa": DWAController}
# the local methods again as the authors' point robot with a 0.105 m safety margin ("-point")
POINT_METHODS = tuple(f"{name}-point" for name in LOCAL_CONTROLLERS)
METHODS = ("grlsnam", "rigid-astar", "deform-astar", *LOCAL_CONTROLLERS, *POINT_METHODS, *RL_METHODS)


def controller_class(name: str):
    """The controller class of a local method (its ``-point`` variant included), else None."""
    return LOCAL_CONTROLLERS.get(name[: -len("-point")] if name in POINT_METHODS else name)


def run_method(name: str, scene: Scene, seed: int = 0, navigator_config=None, local_config: LocalConfig = LocalConfig(),
               meta_policy=None, controller_params: dict | None = None) -> dict:
    """One episode of method ``name``; ``controller_params`` override a local controller's defaults
    (for a deep-RL method: ``{"checkpoint": path}``, else the shipped policy)."""
    if name not in METHODS:
        raise GrlsnamInputError("--method", name, f"unknown method; choose from {list(METHODS)}")
    if name == "grlsnam":
        from ..navigation.navigator import NavigatorConfig, navigate

        return navigate([scene], navigator_config or NavigatorConfig(), meta_policy, seeds=[seed])[0]
    if name == "rigid-astar":
        return run_astar(scene, rigid=True)
    if name == "deform-astar":
        return run_astar(scene, rigid=False)
    if name in RL_METHODS:
        params = dict(controller_params or {})
        checkpoint = params.pop("checkpoint", None)
        if params:
            raise GrlsnamInputError("params", sorted(params), f"{name} takes only 'checkpoint'")
        return run_rl(name, scene, seed, local_config, checkpoint)
    controller = controller_class(name)(**(controller_params or {}))
    controller.name = name
    if name in POINT_METHODS:
        local_config = replace(local_config, robot="point")
    return run_local(scene, controller, local_config, seed)
