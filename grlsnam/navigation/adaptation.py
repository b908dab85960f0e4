"""Online adaptation of the energy weights: secant Gauss-Newton on observables plus a port
correction (paper C.4, E.11-E.13; Algorithm 3 lines 21-32). Vectorised over B robots.

zeta = [beta, lambda, alpha_1..alpha_M, mu] (M active-obstacle slots, padded and masked),
observables y = [-clr, dist, -speed] (eq. 73).
  J~ = (y_t - y_{t-1})(zeta_t - zeta_{t-1})^T / (||dzeta||^2 + eps),  J = rho J + (1 - rho) J~ (75-76)
  dzeta = (J^T J + lambda_zeta I)^-1 J^T dy_des                                            (79)
  zeta <- clip((1 - kappa) zeta + kappa (zeta + dzeta))                                       (80)
  r = dy_des - J dzeta,  u = clip((P^T P + lambda_u)^-1 P^T r)                                (82-84)
  P secant-updated like J (or the diagonal form P = (0, 0, -kappa_v)^T)                       (85-87)

Choices where the paper is open (docs/navigator.md): the secant update is skipped when zeta did
not move (||dzeta|| < 1e-6: the EMA would otherwise decay J towards zero); J starts from a
physically signed prior instead of a random matrix; the clearance target is one-sided (act
only when clr < m_safe, "at least 15 cm") and the progress target asks for the *shortfall* of
the last step's progress below eps_prog (a constant -eps_prog would drive beta up forever);
zeta is projected onto a box of sane values, not only onto R_+ (beta >= 1 keeps the goal pull
alive: a clearance-only objective would otherwise stall the robot in every narrow gate); the
clearance target is capped by what the sensed passage allows (``m_target``); every secant entry
keeps its prior's sign (``sign_floor``, :func:`prior_sign_box`); eq. 79 is solved on the box with
one active-set pass (:func:`box_least_squares`); the speed and progress targets taper near the
goal (``arrive_distance``, :func:`arrival_taper`); and P's secant pairs each dy with the change of
the port applied in the steps that produced it.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, replace

import numpy as np

from ..coefficients import BOX
from ..errors import GrlsnamInputError, is_number, require_numbers

# rows: -clr, dist, -speed ; columns: beta, lambda, alpha (each active), mu
PRIOR_BASE = np.array([[0.05, -0.005, -0.01],
                       [-0.05, 0.0, 0.05],
                       [-0.10, 0.0, 0.20]])   # columns beta, lambda, mu
PRIOR_ALPHA = np.array([-0.03, 0.01, 0.02])
PRIOR_PORT = np.array([0.0, 0.0, -1.0])   # x kappa_v: the diagonal P of eq. 87
PORT_SIGN_FLOOR = 0.2                     # a push along the exit direction always speeds up


@dataclass(frozen=True)
class AdaptationConfig:
    rho: float = 0.9
    rho_port: float = 0.9
    lambda_zeta: float = 1e-4
    lambda_u: float = 1e-2
    eps: float = 1e-8
    kappa_beta: float = 0.05
    kappa_lambda: float = 0.05
    kappa_alpha: float = 0.1
    kappa_mu: float = 0.02
    kappa_v: float = 0.1
    m_safe: float = 0.15
    m_floor: float = 0.05            # the capped clearance target never drops below this
    v_min: float = 0.3
    v_max: float = 0.8               # ours: never outrun the sensor (T_y tau v_max < window margin)
    eps_prog: float = 0.005          # m per step of desired progress
    u_max: float = BOX["port"][1]    # port box
    secant_port: bool = True         # False: the diagonal P = (0, 0, -kappa_v)
    beta_box: tuple = BOX["beta"]    # the boxes are grlsnam.coefficients.BOX (the network's range too)
    lambda_box: tuple = BOX["lam"]
    alpha_box: tuple = BOX["alpha"]
    mu_box: tuple = BOX["mu"]
    max_active: int = 8
    arrive_distance: float = 0.3     # ours: within this of the goal, the wanted speed and progress taper to 0
    sign_floor: float = 0.1          # ours: a secant entry keeps the prior's sign, at least this x its size
    noise_boxes: bool = True         # ours: under sensing noise the mu and alpha boxes rise (:meth:`under_noise`)
    noise_full: float = 0.10         # the sensing-noise sigma (m) from which noise_mu_box / noise_alpha_box hold
    noise_mu_box: tuple = (2.0, 3.0)
    noise_alpha_box: tuple = (3.5, 20.0)

    def __post_init__(self):
        require_numbers(self, "adaptation", ("noise_full",), positive=True)
        if not isinstance(self.noise_boxes, bool):
            raise GrlsnamInputError("adaptation.noise_boxes", self.noise_boxes, "must be true or false")
        for name in ("beta_box", "lambda_box", "alpha_box", "mu_box", "noise_mu_box", "noise_alpha_box"):
            box = getattr(self, name)
            ok = isinstance(box, (tuple, list)) and len(box) == 2 and all(is_number(v) for v in box)
            if not (ok and box[0] <= box[1]):
                raise GrlsnamInputError(f"adaptation.{name}", list(box) if isinstance(box, (tuple, list)) else box,
                                        "must be [lo, hi], two finite numbers with lo <= hi")

    def under_noise(self, sigma: float) -> "AdaptationConfig":
        """The adaptation's boxes at sensing-noise level ``sigma`` (ours, tuned on the robustness-train
        scenes): each bound of the mu and alpha boxes moves linearly from its noise-free value at
        sigma = 0 to ``noise_mu_box`` / ``noise_alpha_box`` at sigma >= ``noise_full`` (mu in [2, 3]
        and alpha >= 3.5 at 0.10, [1, 2] and >= 2 at 0.05): a more damped ring with a stiffer
        barrier keeps off obstacles that are sensed a few centimetres from where they are. Without
        noise (or with ``noise_boxes`` off) it is this config itself, so noise-free runs are unchanged."""
        if not self.noise_boxes or not sigma > 0:
            return self
        f = min(1.0, float(sigma) / self.noise_full)

        def lerp(box, full):
            return tuple(float(a + f * (b - a)) for a, b in zip(box, full))

        return replace(self, mu_box=lerp(self.mu_box, self.noise_mu_box),
                       alpha_box=lerp(self.alpha_box, self.noise_alpha_box))


def arrival_taper(dist, arrive_distance: float) -> np.ndarray:
    """The factor min(1, dist / arrive_distance) on the wanted speed and progress: a robot must
    stop at its goal, so near it the targets ask for less (a constant v_min would push through it)."""
    return np.minimum(1.0, np.asarray(dist, dtype=np.float64) / arrive_distance) if arrive_distance > 0 else \
        np.ones(np.shape(dist))


def prior_sign_box(prior: np.ndarray, floor: float) -> tuple[np.ndarray, np.ndarray]:
    """The (lo, hi) box the secant entries are clipped to each step so that they keep the prior's
    sign pattern: an entry whose prior is nonzero keeps that sign with at least ``floor`` x the
    prior's magnitude, the others are free (a sensitivity estimated from a coincidence, e.g.
    slowing down on arrival while beta rose, cannot turn a lever round)."""
    return np.where(prior > 0, floor * prior, -np.inf), np.where(prior < 0, floor * prior, np.inf)


def _tikhonov(J, dy, mask, lam):
    """(J^T J + lam I)^-1 J^T dy per robot over the columns in ``mask`` (eq. 79), and which robots'
    systems were finite (the others get dz = 0)."""
    P = J.shape[2]
    eye = _eye(P)
    J = J * mask[:, None, :]
    A = np.einsum("bij,bik->bjk", J, J) + lam * eye[None]
    rhs = np.einsum("bij,bi->bj", J, dy)
    ok = (np.isfinite(A).all(axis=(1, 2)) & np.isfinite(rhs).all(axis=1)
          & (np.abs(A).max(axis=(1, 2)) < 1e12) & (np.abs(rhs).max(axis=1) < 1e12))
    if not ok.all():
        A[~ok], rhs[~ok] = eye, 0.0
    return np.linalg.solve(A, rhs[..., None])[..., 0] * mask, ok


@functools.lru_cache(maxsize=8)
def _eye(n: int) -> np.ndarray:
    eye = np.eye(n)
    eye.flags.writeable = False
    return eye


def box_least_squares(J, dy, mask, zeta, lo, hi, lam):
    """Eq. 79 on the box of eq. 80, one active-set pass: a weight already at a bound that the step
    pushes further out is dropped and the rest re-solved (ours: otherwise a weight clipped at its
    bound still takes its share of the step, and the others stop short)."""
    dz, ok = _tikhonov(J, dy, mask, lam)
    blocked = mask & (((zeta <= lo) & (dz < 0)) | ((zeta >= hi) & (dz > 0)))
    if blocked.any():
        again = blocked.any(axis=1)
        dz2, ok2 = _tikhonov(J[again], dy[again], mask[again] & ~blocked[again], lam)
        dz[again], ok[again] = dz2, ok[again] & ok2
    return dz, ok


def pad_ids(alpha_ids, alpha_vals, batch: int, m: int):
    """Per-robot id / value lists -> (B, m) arrays, ids padded with -1 (values with 0)."""
    if isinstance(alpha_ids, np.ndarray):
        return alpha_ids[:, :m].astype(np.int64), np.asarray(alpha_vals, dtype=np.float64)[:, :m]
    ids = np.full((batch, m), -1, dtype=np.int64)
    vals = np.zeros((batch, m))
    for b, (i, v) in enumerate(zip(alpha_ids, alpha_vals)):
        k = min(len(i), m)
        ids[b, :k] = np.asarray(i[:k], dtype=np.int64)
        vals[b, :k] = np.asarray(v[:k], dtype=np.float64)
    return ids, vals


class SecantAdapter:
    """Per-robot secant Jacobians with EMA, batched least squares, projected updates and port.

    Everything is a (B, ...) array: the columns of the base weights (beta, lambda, mu) in
    ``J_base`` (B, 3, 3), the alpha columns in ``J_alpha`` (B, n_ids, 3) indexed by obstacle id
    (grown on demand, new ids start from the prior), and the previous zeta as base values plus the
    (id, alpha) pairs of the previous active set.
    """

    def __init__(self, batch: int, config: AdaptationConfig = AdaptationConfig()):
        self.cfg = config
        self.batch = batch
        m = config.max_active
        self.J_base = np.repeat(PRIOR_BASE[None], batch, 0)             # (B, 3, 3)
        self.J_alpha = np.repeat(np.repeat(PRIOR_ALPHA[None, None], 64, 1), batch, 0)   # (B, n_ids, 3)
        self.P = np.repeat((PRIOR_PORT * config.kappa_v)[None, :, None], batch, 0)      # (B, 3, 1)
        self.prev_y = np.full((batch, 3), np.nan)
        self.prev_valid = np.zeros(batch, dtype=bool)   # robot has a previous zeta
        self.prev_base = np.zeros((batch, 3))           # previous beta, lambda, mu
        self.prev_ids = np.full((batch, m), -1, dtype=np.int64)
        self.prev_vals = np.zeros((batch, m))
        self.prev_u = np.zeros(batch)                   # the port this adapter last proposed
        self.prev2_u = np.zeros(batch)                  # the port applied one step before the last (paired once prev_y is finite)
        self.prev_dist = np.full(batch, np.nan)
        self.m = m
        # per-column step sizes and boxes of zeta = [beta, lambda, alpha_1..alpha_M, mu], and the
        # sign boxes of the secant entries: fixed by the config
        c = config
        self._kappa = np.array([c.kappa_beta, c.kappa_lambda] + [c.kappa_alpha] * m + [c.kappa_mu])
        self._lo = np.array([c.beta_box[0], c.lambda_box[0]] + [c.alpha_box[0]] * m + [c.mu_box[0]])
        self._hi = np.array([c.beta_box[1], c.lambda_box[1]] + [c.alpha_box[1]] * m + [c.mu_box[1]])
        self._sign_base = prior_sign_box(PRIOR_BASE, c.sign_floor) if c.sign_floor > 0 else None
        self._sign_alpha = prior_sign_box(PRIOR_ALPHA, c.sign_floor) if c.sign_floor > 0 else None
        self._sign_port = prior_sign_box(PRIOR_PORT[:, None] * c.kappa_v, PORT_SIGN_FLOOR)

    def _grow(self, max_id: int):
        n = self.J_alpha.shape[1]
        if max_id < n:
            return
        extra = max(n, max_id + 1 - n)
        self.J_alpha = np.concatenate([self.J_alpha, np.broadcast_to(PRIOR_ALPHA, (self.batch, extra, 3))], axis=1)

    def targets(self, clr, dist, speed, m_target=None):
        """dy_des = y* - y with the one-sided clearance and progress-shortfall targets.

        ``m_target`` (per robot, <= m_safe) caps the clearance target at what the sensed passage
        allows: inside a gap narrower than the ring plus 2 m_safe the full margin is unattainable.
        """
        c = self.cfg
        dy = np.zeros((len(clr), 3))
        m = np.full(len(clr), c.m_safe) if m_target is None else np.minimum(m_target, c.m_safe)
        dy[:, 0] = np.minimum(clr - m, 0.0)
        taper = arrival_taper(dist, c.arrive_distance)
        eps_prog = c.eps_prog * taper
        progress = np.where(np.isfinite(self.prev_dist), self.prev_dist - dist, eps_prog)
        dy[:, 1] = -np.maximum(eps_prog - progress, 0.0)
        want = np.where(clr >= m, np.maximum(speed, c.v_min * taper), speed)
        want = np.minimum(want, c.v_max)
        dy[:, 2] = -want + speed
        return dy

    def step(self, active_mask, clr, dist, speed, beta, lam, mu, alpha_ids, alpha_vals, m_target=None, port=None):
        """One adaptation step for the robots in ``active_mask``.

        ``beta``, ``lam``, ``mu``, the alphas and ``port`` are the values applied in the step that
        produced the observables (``port=None``: the port this adapter proposed last).

        ``alpha_ids`` / ``alpha_vals``: ids and current alpha of each robot's active set I_t, as
        (B, M) arrays (ids padded with -1) or per-robot lists. Returns new (beta, lam, mu, alpha
        (B, M), port, residual, dy_des) arrays; inactive robots keep their values.
        """
        c = self.cfg
        B, M = self.batch, self.m
        active_mask = np.asarray(active_mask, dtype=bool)
        ids, vals = pad_ids(alpha_ids, alpha_vals, B, M)
        valid = (ids >= 0) & active_mask[:, None]
        if ids.size:
            self._grow(int(ids.max()))
        y = np.column_stack([-clr, dist, -speed])
        dy_des = self.targets(clr, dist, speed, m_target)
        base = np.column_stack([beta, lam, mu]).astype(np.float64)

        # secant update of the columns whose parameter moved (eqs. 75-76): base always, an alpha
        # when its obstacle was in the previous active set too
        match = (ids[:, :, None] == self.prev_ids[:, None, :]) & valid[:, :, None]
        has_prev = match.any(axis=2)
        prev_alpha = np.sum(match * self.prev_vals[:, None, :], axis=2)
        dz_base = base - self.prev_base
        dz_alpha = np.where(has_prev, vals - prev_alpha, 0.0)
        nz = np.sum(dz_base ** 2, axis=1) + np.sum(dz_alpha ** 2, axis=1)
        upd = active_mask & self.prev_valid & np.all(np.isfinite(self.prev_y), axis=1) & (nz > 1e-12)
        if upd.any():
            dyv = np.where(upd[:, None], y - self.prev_y, 0.0)
            scale = 1.0 / (nz + c.eps)
            col = dyv[:, :, None] * (dz_base * scale[:, None])[:, None, :]           # (B, 3, 3)
            self.J_base = np.where(upd[:, None, None], c.rho * self.J_base + (1 - c.rho) * col, self.J_base)
            sel = has_prev & upd[:, None]
            if sel.any():
                bb, ss = np.nonzero(sel)
                ii = ids[bb, ss]
                acol = dyv[bb] * (dz_alpha[bb, ss] * scale[bb])[:, None]
                self.J_alpha[bb, ii] = c.rho * self.J_alpha[bb, ii] + (1 - c.rho) * acol
        if self._sign_base is not None:   # the prior's signs, at the config's floor
            self.J_base = np.clip(self.J_base, *self._sign_base)
            self.J_alpha = np.clip(self.J_alpha, *self._sign_alpha)
        # a secant estimate that overflowed (a deep penetration run through contact) carries no
        # information: that robot's Jacobians restart from the prior instead of breaking the solve
        broken = ~(np.all(np.isfinite(self.J_base), axis=(1, 2)) & np.all(np.isfinite(self.J_alpha), axis=(1, 2)))
        if broken.any():
            self.J_base[broken] = PRIOR_BASE
            self.J_alpha[broken] = PRIOR_ALPHA
        self.prev_valid |= active_mask
        self.prev_base = np.where(active_mask[:, None], base, self.prev_base)
        self.prev_ids = np.where(active_mask[:, None], np.where(valid, ids, -1), self.prev_ids)
        self.prev_vals = np.where(active_mask[:, None], vals, self.prev_vals)

        # J (B, 3, 3 + M): columns beta, lambda, alpha slots, mu; zeta, step sizes and boxes alike
        P = 3 + M
        J = np.zeros((B, 3, P))
        J[:, :, 0], J[:, :, 1], J[:, :, 2 + M] = self.J_base[:, :, 0], self.J_base[:, :, 1], self.J_base[:, :, 2]
        J[:, :, 2:2 + M] = np.where(valid[:, None, :],
                                    np.take_along_axis(self.J_alpha, np.maximum(ids, 0)[:, :, None], axis=1)
                                    .transpose(0, 2, 1), 0.0)
        zeta = np.zeros((B, P))
        zeta[:, 0], zeta[:, 1], zeta[:, 2 + M] = base[:, 0], base[:, 1], base[:, 2]
        zeta[:, 2:2 + M] = np.where(valid, vals, 0.0)
        mask = np.zeros((B, P), dtype=bool)
        mask[:, [0, 1, 2 + M]] = active_mask[:, None]
        mask[:, 2:2 + M] = valid
        kappa, lo, hi = self._kappa, self._lo, self._hi
        dz, ok = box_least_squares(J, dy_des, mask, zeta, lo, hi, c.lambda_zeta)
        # a non-finite or overflowing system (a ring thrown out of a deep penetration run through
        # contact): no update for that robot this step, and its secant Jacobians restart next step
        self.J_base[~ok], self.J_alpha[~ok] = PRIOR_BASE, PRIOR_ALPHA
        J = J * mask[:, None, :]
        new = np.where(mask, np.clip(zeta + kappa * dz, lo, hi), zeta)
        residual = np.where(ok[:, None], dy_des - np.einsum("bij,bj->bi", J, dz), 0.0)
        # port correction: P's secant first (eq. 85), pairing this step's dy with the change of the
        # port that was applied in the steps that produced it (u_t - u_{t-1}), then u_{t+1} (eqs. 82-84)
        applied = self.prev_u if port is None else np.asarray(port, dtype=np.float64)
        if c.secant_port:
            du = applied - self.prev2_u
            ok = ((np.abs(du) > 1e-9) & np.all(np.isfinite(self.prev_y), axis=1) & np.all(np.isfinite(y), axis=1)
                  & active_mask)   # a finite prev_y: the robot has applied a port before
            with np.errstate(invalid="ignore", over="ignore"):  # rows with a non-finite y are masked out by ok
                tilde = (y - np.where(np.isfinite(self.prev_y), self.prev_y, y)) * (du / (du * du + c.eps))[:, None]
            self.P[ok, :, 0] = c.rho_port * self.P[ok, :, 0] + (1 - c.rho_port) * tilde[ok]
            # keep the speed sensitivity's sign physical (a push along the exit direction speeds up)
            self.P = np.clip(self.P, *self._sign_port)   # the prior's sign, at PORT_SIGN_FLOOR
        Pm = self.P
        u = np.einsum("bij,bi->bj", Pm, residual)[:, 0] / (np.einsum("bij,bij->b", Pm, Pm) + c.lambda_u)
        u = np.clip(np.where(np.isfinite(u), u, 0.0), -c.u_max, c.u_max)  # never a NaN port
        u = np.where(active_mask, u, 0.0)
        self.prev2_u = np.where(active_mask, applied, self.prev2_u)
        self.prev_u = np.where(active_mask, u, self.prev_u)
        self.prev_y = np.where(active_mask[:, None], y, self.prev_y)
        self.prev_dist = np.where(active_mask, dist, self.prev_dist)
        out_alpha = np.where(active_mask[:, None], new[:, 2:2 + M], vals)
        keep = ~active_mask
        beta_new = np.where(keep, beta, new[:, 0])
        lam_new = np.where(keep, lam, new[:, 1])
        mu_new = np.where(keep, mu, new[:, 2 + M])
        return beta_new, lam_new, mu_new, out_alpha, u, residual, dy_des
