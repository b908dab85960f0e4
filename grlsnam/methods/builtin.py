"""The built-in methods, registered in the order the command line and the reports list them."""

from __future__ import annotations

from .astar import AStarMethod
from .deep_rl import DeepRLMethod
from .local import LocalMethod
from .navigator import GrlsnamMethod
from .registry import register


def _register_builtin():
    from ..baselines.cbf import CBFController
    from ..baselines.deep_rl import ALGOS, CONTROLS
    from ..baselines.dwa import DWAController
    from ..baselines.potential_field import PotentialField

    register(GrlsnamMethod())
    register(AStarMethod("rigid-astar", True, "A* on the true map for the rigid disc of r_rest (global reference)"))
    register(AStarMethod("deform-astar", False, "A* on the true map for the ring at any scale (global reference)"))
    local = {"potential-field": (PotentialField, "attractive/repulsive potential field on the sensed world"),
             "cbf": (CBFController, "control-barrier-function QP filter (OSQP) of a nominal velocity"),
             "dwa": (DWAController, "dynamic window approach: sampled velocities scored on the sensed world")}
    for name, (cls, what) in local.items():
        register(LocalMethod(name, cls, f"{what}, the ring's rigid disc"))
    for name, (cls, what) in local.items():   # the local methods again as the authors' point robot
        register(LocalMethod(f"{name}-point", cls, f"{what}, the authors' point robot (0.105 m margin)", robot="point"))
    for algo in ALGOS:
        for control in CONTROLS:
            robot = ", the authors' point robot (0.105 m margin)" if control.endswith("-point") else ""
            register(DeepRLMethod(f"{algo}-{control}", f"deep RL: {algo.upper()} policy, {control} control{robot}, on StageNav"))


_register_builtin()
