"""The secant adaptation (paper C.4, eqs. 73-87) on Warp arrays: :class:`PreparedSecantAdapter`.

The same state as the numpy :class:`~grlsnam.navigation.adaptation.SecantAdapter` (which stays as
the reference, tests/test_prepared_step.py), held in Warp arrays so that a navigator step adapts
all B robots in one launch (``warp_kernels.secant_adaptation``). :meth:`step` has the reference's
numpy interface (one launch of the secant step alone); the navigator launches the fused kernel,
which also picks the active set and the clearance target, on the same arrays (:attr:`structs`).
"""

from __future__ import annotations

import numpy as np
import warp as wp

import warp_kernels  # noqa: F401
from warp_kernels import secant_adaptation as ka

from .adaptation import PORT_SIGN_FLOOR, PRIOR_ALPHA, PRIOR_BASE, PRIOR_PORT, AdaptationConfig, pad_ids, prior_sign_box

ALPHA_ROWS = 64   # the secant alpha table's first capacity (obstacle ids); it doubles as the map grows


def _box(lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """(2, ...) float64 of a (lo, hi) box with the infinities kept (the kernel's clip bounds)."""
    return np.stack([lo, hi]).astype(np.float64)


class PreparedSecantAdapter:
    """B robots' secant Jacobians, port secant and previous values as Warp arrays (float64)."""

    def __init__(self, batch: int, config: AdaptationConfig = AdaptationConfig(), *, dhat: float = 0.0,
                 extent0: float = 0.0, s_min: float = 0.0, use_port: bool = True, alpha_rows: int = ALPHA_ROWS):
        c = self.cfg = config
        self.batch = B = batch
        M = self.m = config.max_active
        P = 3 + M
        prm = ka.AdaptParams()
        for name in ("rho", "rho_port", "lambda_zeta", "lambda_u", "eps", "m_safe", "m_floor", "v_min", "v_max",
                     "eps_prog", "u_max", "arrive_distance"):
            setattr(prm, name, float(getattr(c, name)))
        prm.secant_port = int(c.secant_port)
        prm.sign_floor = int(c.sign_floor > 0)
        prm.dhat, prm.extent0, prm.s_min = float(dhat), float(extent0), float(s_min)
        prm.use_port = int(use_port)
        prm.max_active = M
        self.params = prm
        f64 = wp.float64
        self.kappa = wp.array([c.kappa_beta, c.kappa_lambda] + [c.kappa_alpha] * M + [c.kappa_mu], dtype=f64)
        self.lo = wp.array([c.beta_box[0], c.lambda_box[0]] + [c.alpha_box[0]] * M + [c.mu_box[0]], dtype=f64)
        self.hi = wp.array([c.beta_box[1], c.lambda_box[1]] + [c.alpha_box[1]] * M + [c.mu_box[1]], dtype=f64)
        self.prior_base = wp.array(PRIOR_BASE, dtype=f64)
        self.prior_alpha = wp.array(PRIOR_ALPHA, dtype=f64)
        floor = c.sign_floor if c.sign_floor > 0 else 1.0   # unused when sign_floor is 0
        self.sign_base = wp.array(_box(*prior_sign_box(PRIOR_BASE, floor)), dtype=f64)
        self.sign_alpha = wp.array(_box(*prior_sign_box(PRIOR_ALPHA, floor)), dtype=f64)
        self.sign_port = wp.array(_box(*prior_sign_box(PRIOR_PORT * c.kappa_v, PORT_SIGN_FLOOR)), dtype=f64)
        self.j_base = wp.array(np.repeat(PRIOR_BASE[None], B, 0), dtype=f64)
        self.j_alpha = wp.array(np.broadcast_to(PRIOR_ALPHA, (B, alpha_rows, 3)).copy(), dtype=f64)
        self.p_port = wp.array(np.repeat((PRIOR_PORT * c.kappa_v)[None], B, 0), dtype=f64)
        self.prev_y = wp.array(np.full((B, 3), np.nan), dtype=f64)
        self.prev_valid = wp.zeros(B, dtype=wp.int32)
        self.prev_base = wp.zeros((B, 3), dtype=f64)
        self.prev_ids = wp.array(np.full((B, M), -1, dtype=np.int64), dtype=wp.int64)
        self.prev_vals = wp.zeros((B, M), dtype=f64)
        self.prev_u = wp.zeros(B, dtype=f64)
        self.prev2_u = wp.zeros(B, dtype=f64)
        self.prev_dist = wp.array(np.full(B, np.nan), dtype=f64)
        self.work = wp.zeros((B, P, P + ka.N_WORK_EXTRA), dtype=f64)
        self.alpha_out = wp.zeros((B, M), dtype=f64)
        self.residual = wp.zeros((B, 3), dtype=f64)
        self.u = wp.zeros(B, dtype=f64)
        self._structs = None

    @property
    def alpha_rows(self) -> int:
        return self.j_alpha.shape[1]

    def grow(self, max_id: int) -> bool:
        """Make room in the secant alpha table for obstacle ids up to ``max_id`` (new rows start
        from the prior). Returns whether the table was reallocated (prepared launches must then
        be prepared again)."""
        n = self.alpha_rows
        if max_id < n:
            return False
        rows = n
        while rows <= max_id:
            rows *= 2
        table = np.broadcast_to(PRIOR_ALPHA, (self.batch, rows, 3)).copy()
        table[:, :n] = self.j_alpha.numpy()
        self.j_alpha = wp.array(table, dtype=wp.float64)
        self._structs = None
        return True

    @property
    def structs(self) -> tuple:
        """(SecantBoxes, SecantState) over the arrays bound now (made again after ``grow``)."""
        if self._structs is None:
            structs = []
            for struct in (ka.SecantBoxes, ka.SecantState):   # each field is this adapter's array of its name
                value = struct()
                for name in struct.vars:
                    setattr(value, name, getattr(self, name))
                structs.append(value)
            self._structs = tuple(structs)
        return self._structs

    def step(self, active_mask, clr, dist, speed, beta, lam, mu, alpha_ids, alpha_vals, m_target=None, port=None):
        """:meth:`SecantAdapter.step` in one launch: the same arguments and the same returns
        (new beta, lam, mu, alpha (B, M), port u, residual; the reference's dy_des is not kept)."""
        B, M = self.batch, self.m
        ids, vals = pad_ids(alpha_ids, alpha_vals, B, M)
        if ids.size and ids.max() >= 0:
            self.grow(int(ids.max()))
        f = lambda v: wp.array(np.asarray(v, dtype=np.float64).reshape(B), dtype=wp.float64)
        m_t = np.full(B, np.inf) if m_target is None else m_target
        applied = self.prev_u.numpy() if port is None else port
        coef = [f(beta), f(lam), f(mu)]
        wp.launch(ka.secant_step_kernel, dim=B,
                  inputs=[self.params, *self.structs, wp.array(np.asarray(active_mask, dtype=np.int32), dtype=wp.int32),
                          f(clr), f(dist), f(speed), f(m_t), f(applied), wp.array(ids, dtype=wp.int64),
                          wp.array(vals, dtype=wp.float64), *coef])
        beta_n, lam_n, mu_n = (a.numpy().copy() for a in coef)
        return beta_n, lam_n, mu_n, self.alpha_out.numpy().copy(), self.u.numpy().copy(), self.residual.numpy().copy()

    def numpy(self) -> dict:
        """The state as numpy arrays, named as the reference's attributes (J_base, J_alpha, P, ...)."""
        return {"J_base": self.j_base.numpy().copy(), "J_alpha": self.j_alpha.numpy().copy(),
                "P": self.p_port.numpy().copy()[:, :, None], "prev_y": self.prev_y.numpy().copy(),
                "prev_valid": self.prev_valid.numpy().astype(bool), "prev_base": self.prev_base.numpy().copy(),
                "prev_ids": self.prev_ids.numpy().copy(), "prev_vals": self.prev_vals.numpy().copy(),
                "prev_u": self.prev_u.numpy().copy(), "prev2_u": self.prev2_u.numpy().copy(),
                "prev_dist": self.prev_dist.numpy().copy()}
