"""Per-robot controls of the potential (paper eqs. 45-46, Appendix E.2): the goal x_g, the energy
weights beta, lambda, alpha_k (and alpha for the raster), the FPE friction mu and the port u_f."""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np
import warp as wp

from warp_kernels import types as wt

from ..coefficients import E2_DEFAULTS
from .model import RingModel


@dataclass(frozen=True)   # the kernels' structs hold these very arrays: write into them, never rebind
class RingControls:
    """Per-robot energy weights and inputs of eq. 45/46: x_g, beta, lambda, alpha_k, mu, u_f."""

    goal: wp.array
    beta: wp.array
    lam: wp.array
    alpha: wp.array
    alpha_raster: wp.array
    mu: wp.array
    port: wp.array
    active: wp.array

    @classmethod
    def constant(cls, model: RingModel, batch: int, n_obstacles: int, goal=(0.0, 0.0), beta=E2_DEFAULTS["beta"],
                 lam=E2_DEFAULTS["lam"], alpha=E2_DEFAULTS["alpha"], mu=E2_DEFAULTS["mu"], port=(0.0, 0.0),
                 requires_grad=False) -> "RingControls":
        """The constant meta-policy of paper E.2 (``grlsnam.coefficients.E2_DEFAULTS``)."""
        T, V = model.dtype, model.vec
        kw = dict(requires_grad=requires_grad)
        col = lambda v: np.broadcast_to(np.asarray(v, dtype=np.float64), (batch,)).copy()
        vec = lambda v: np.broadcast_to(np.asarray(v, dtype=np.float64), (batch, 2)).copy()
        return cls(
            goal=wp.array(vec(goal), dtype=V, **kw),
            beta=wp.array(col(beta), dtype=T, **kw),
            lam=wp.array(col(lam), dtype=T, **kw),
            alpha=wp.array(np.broadcast_to(np.asarray(alpha, dtype=np.float64), (batch, max(n_obstacles, 1))).copy(), dtype=T, **kw),
            alpha_raster=wp.array(col(alpha), dtype=T, **kw),
            mu=wp.array(col(mu), dtype=T, **kw),
            port=wp.array(vec(port), dtype=V, **kw),
            active=wp.array(np.ones(batch, dtype=np.int32), dtype=wp.int32),
        )

    @property
    def arrays(self):
        return [self.goal, self.beta, self.lam, self.alpha, self.alpha_raster, self.mu, self.port]

    @functools.cached_property
    def ctl(self):
        """All but alpha as the kernels' ``Controls`` struct (the same arrays)."""
        return wt.make_struct(wt.CONTROLS, self)

    @property
    def kernel_args(self) -> dict:
        """``alpha`` travels alone: the contact loop's hand-written adjoint writes its gradient
        (warp_kernels.types explains why that cannot be a struct field)."""
        return {"ctl": self.ctl, "alpha": self.alpha}
