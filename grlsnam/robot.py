"""The ring robot's parameters and the names every other list is derived from, without Warp:
scene data, generators and the dungeon loader read these, and importing them does not start the
physics engine. :mod:`grlsnam.physics` builds its Warp model from :class:`RingParams`.

The state field names (q = (o, theta, s, psi) and their momenta) order the physics state, the
torch bridge's inputs and the training dataset's windows; the E.2 coefficients live in
:mod:`grlsnam.coefficients`.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from .errors import GrlsnamInputError, is_number

# the state of one ring: configuration q, then its momenta p (one array each)
STATE_FIELDS = ("center", "theta", "scale", "psi", "p_center", "p_theta", "p_scale", "p_psi")


# Valid range of each RingParams field: (low, high, low end open). Documented in docs/physics.md;
# the masses reach 1e12 because the rigid ablation freezes the shape with mass_shape = 1e9.
RING_PARAM_RANGES = {
    "n_ctrl": (4, 256, False), "n_samples": (4, 4096, False),
    "rest_radius": (0.0, 5.0, True), "s_min": (0.05, 1.0, False), "s_max": (1.0, 5.0, False),
    "dhat": (0.0, 5.0, True), "barrier_dc": (0.0, 0.5, True),
    "k_bulk": (0.0, 1e4, False), "area_alpha": (0.0, 1e4, False), "area_beta": (0.0, 1e4, False),
    "k_smooth": (0.0, 1e4, False), "k_stretch": (0.0, 1e4, False), "k_target": (0.0, 1e4, False),
    "soft_kappa": (0.0, 1e4, True), "soft_dclip": (0.0, 10.0, True), "soft_dcap": (0.0, 10.0, True),
    "mass_center": (0.0, 1e12, True), "inertia": (0.0, 1e12, True), "mass_scale": (0.0, 1e12, True),
    "mass_shape": (0.0, 1e12, True),
    "gamma_center": (0.0, 100.0, False), "gamma_theta": (0.0, 100.0, False), "gamma_scale": (0.0, 100.0, False),
    "gamma_shape": (0.0, 100.0, False), "contact_mu": (0.0, 1.0, False),
    "dt": (0.0, 0.1, True), "goal_huber": (0.0, 100.0, False), "safe_step": (0, 1, False),
}


@dataclass(frozen=True)
class RingParams:
    """Constants of the ring robot; defaults from the paper (App. C, E) and the project's choices,
    each with its source in docs/physics.md ("Defaults"), valid ranges in RING_PARAM_RANGES."""

    n_ctrl: int = 20
    n_samples: int = 64
    rest_radius: float = 0.35
    s_min: float = 0.5
    s_max: float = 1.5
    dhat: float = 0.5
    barrier_dc: float = 0.01
    k_bulk: float = 1.5
    area_alpha: float = 0.25
    area_beta: float = 2.5
    k_smooth: float = 0.005
    k_stretch: float = 2.0
    k_target: float = 10.0
    soft_kappa: float = 50.0
    soft_dclip: float = 1.0
    soft_dcap: float = 1.0
    mass_center: float = 1.5
    inertia: float = 0.6
    mass_scale: float = 0.5
    mass_shape: float = 0.3
    gamma_center: float = 4.0
    gamma_theta: float = 1.6
    gamma_scale: float = 2.0
    gamma_shape: float = 2.0
    contact_mu: float = 0.1
    dt: float = 0.03
    goal_huber: float = 0.5
    safe_step: int = 1      # 1: conservative advancement bounds every step (no sample crosses a sensed surface); 0: plain

    def __post_init__(self):
        for f in dataclasses.fields(self):
            v = getattr(self, f.name)
            lo, hi, lo_open = RING_PARAM_RANGES[f.name]
            integer = f.type in (int, "int")
            if not is_number(v) or (integer and int(v) != v):
                raise GrlsnamInputError(f"robot.{f.name}", v, "must be a finite " + ("integer" if integer else "number"))
            if v < lo or v > hi or (lo_open and v == lo):
                raise GrlsnamInputError(f"robot.{f.name}", v, f"must be in {'(' if lo_open else '['}{lo:g}, {hi:g}]")
            object.__setattr__(self, f.name, int(v) if integer else float(v))  # 8.0 -> 8 (a size)
        if self.n_samples < self.n_ctrl:
            raise GrlsnamInputError("robot.n_samples", self.n_samples, "must be at least n_ctrl")
        if self.s_min > 1.0 or self.s_max < 1.0:
            raise GrlsnamInputError("robot.s_min" if self.s_min > 1.0 else "robot.s_max",
                                    self.s_min if self.s_min > 1.0 else self.s_max, "need s_min <= 1 <= s_max")

    @property
    def shrink(self) -> float:
        """Radius of the undeformed B-spline at its knots over the control radius: (2 + cos(2 pi/n)) / 3."""
        return (2.0 + np.cos(2.0 * np.pi / self.n_ctrl)) / 3.0

    @property
    def r_min(self) -> float:
        """Ring radius at minimum scale (the radius the planners must clear)."""
        return self.s_min * self.rest_radius
