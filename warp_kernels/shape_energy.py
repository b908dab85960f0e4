"""Shape energies of the ring (paper D.3, eqs. 57-59), in the body frame.

They act on the body-frame curve A(u) = sum_i N_i(u)(P0_i + psi_i), so they constrain the
shape offsets psi and never fight the scale s (which the bulk energy governs):
  smoothness  (eq. 57): sum_j w_j (kappa_j - kappa_ref_j)^2, kappa = A' x A'' / |A'|^3
  stretching  (eq. 58): sum_j w_j (|A'_j| - l_ref_j)^2
  target      (eq. 59): mean_i ||psi_i||^2  (P_target = the rest circle)
"""

from typing import Any

import warp as wp

from .bspline import cross2


@wp.func
def curvature(a1: Any, a2: Any):
    """Signed curvature of a planar curve from its first two derivatives."""
    length = wp.length(a1)
    return cross2(a1, a2) / (length * length * length)


@wp.func
def curvature_grad(a1: Any, a2: Any):
    """(d kappa / d a1, d kappa / d a2)."""
    length = wp.length(a1)
    l3 = length * length * length
    c = cross2(a1, a2)
    da1 = wp.vector(a2[1], -a2[0]) / l3 - a1 * (type(c)(3.0) * c / (l3 * length * length))
    da2 = wp.vector(-a1[1], a1[0]) / l3
    return da1, da2


@wp.func
def smoothness_density(a1: Any, a2: Any, kappa_ref: Any):
    dk = curvature(a1, a2) - kappa_ref
    return dk * dk


@wp.func
def smoothness_density_grad(a1: Any, a2: Any, kappa_ref: Any):
    dk = curvature(a1, a2) - kappa_ref
    g1, g2 = curvature_grad(a1, a2)
    two = type(dk)(2.0)
    return g1 * (two * dk), g2 * (two * dk)


@wp.func
def stretch_density(a1: Any, l_ref: Any):
    e = wp.length(a1) - l_ref
    return e * e


@wp.func
def stretch_density_grad(a1: Any, l_ref: Any):
    e = wp.length(a1) - l_ref
    return wp.normalize(a1) * (type(e)(2.0) * e)
