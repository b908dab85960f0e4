"""The Hamiltonian's coefficients zeta = (beta, lambda, alpha_i, mu, u_f) in one place: their E.2
initial values and the box that the online adaptation projects onto (eq. 80, E.12).

The learned meta-policy's outputs span exactly this box (``grlsnam.learning.meta_policy_net``), so a
proposal is never clipped away by the adaptation's first step, and no list of bounds has to be
kept in step by hand. Every other module reads these values from here.
"""

from __future__ import annotations

from types import MappingProxyType

import numpy as np

# E.2: beta 2.0, lambda 1.0, alpha_i 1.5, mu 0.1, u_f 0
E2_DEFAULTS = MappingProxyType({"beta": 2.0, "lam": 1.0, "alpha": 1.5, "mu": 0.1, "port": 0.0})

# the projection box of the adaptation (beta >= 1 keeps the goal pull alive, see adaptation.py);
# u_f is the scalar port along the heading to the stage exit
BOX = MappingProxyType({
    "beta": (1.0, 4.0),
    "lam": (1.0, 4.0),
    "alpha": (0.5, 20.0),
    "mu": (0.0, 1.0),
    "port": (-1.5, 1.5),
})

# coefficients whose range spans more than a decade are parameterised in log space by the network
LOG_SCALED = frozenset({"alpha"})


def box_width(name: str) -> float:
    lo, hi = BOX[name]
    return hi - lo


def from_fraction(name: str, f):
    """A fraction f in [0, 1] of the box (numpy or torch) -> the coefficient: lo + (hi - lo) f, or
    lo (hi / lo)^f for the LOG_SCALED ones."""
    lo, hi = BOX[name]
    return lo * (hi / lo) ** f if name in LOG_SCALED else lo + (hi - lo) * f


def to_fraction(name: str, value) -> np.ndarray:
    """Inverse of :func:`from_fraction` (numpy)."""
    lo, hi = BOX[name]
    v = np.asarray(value, dtype=np.float64)
    return np.log(v / lo) / np.log(hi / lo) if name in LOG_SCALED else (v - lo) / (hi - lo)


def from_unconstrained(name: str, z):
    """An unconstrained value (torch tensor) -> the coefficient in its box, through a sigmoid
    (geometrically for LOG_SCALED ones). Used by the network's heads and the teacher alike."""
    return from_fraction(name, z.sigmoid())


def to_unconstrained(name: str, value, margin: float = 1e-4) -> np.ndarray:
    """Inverse of :func:`from_unconstrained` (numpy), the value kept ``margin`` of the box inside."""
    f = np.clip(to_fraction(name, value), margin, 1 - margin)
    return np.log(f / (1 - f))


def near_bound(name: str, values, fraction: float = 0.01) -> np.ndarray:
    """Which values lie within ``fraction`` of the box width of one of its bounds."""
    lo, hi = BOX[name]
    v = np.asarray(values, dtype=np.float64)
    return (v < lo + fraction * (hi - lo)) | (v > hi - fraction * (hi - lo))


def port_direction(target, position) -> np.ndarray:
    """The unit vector u_hat (B, 2) from each position to its target: the scalar port u_f acts as
    the force u_f u_hat on the centre (the navigator, the teacher and the coeff control alike)."""
    d = np.asarray(target, dtype=np.float64) - np.asarray(position, dtype=np.float64)
    return d / np.maximum(np.linalg.norm(d, axis=1, keepdims=True), 1e-9)
