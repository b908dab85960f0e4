"""Reference implementation of the secant adaptation (paper eqs. 73-87) as a plain per-robot loop."""

import numpy as np

from grlsnam.navigation.adaptation import PORT_SIGN_FLOOR, PRIOR_ALPHA, PRIOR_BASE, PRIOR_PORT, AdaptationConfig


def _signed(value: float, prior: float, floor: float) -> float:
    """One secant entry kept on its prior's side (at least floor x |prior| away from zero)."""
    if prior > 0:
        return max(value, floor * prior)
    if prior < 0:
        return min(value, floor * prior)
    return value


class LoopSecantAdapter:
    """The first, per-robot-loop implementation (dicts keyed by obstacle id), kept as the test's
    reference for the vectorised :class:`grlsnam.navigation.adaptation.SecantAdapter`."""

    def __init__(self, batch: int, config: AdaptationConfig = AdaptationConfig()):
        self.cfg = config
        self.batch = batch
        m = config.max_active
        self.J_base = np.repeat(PRIOR_BASE[None], batch, 0)             # (B, 3, 3)
        self.J_alpha = [dict() for _ in range(batch)]                     # obstacle id -> (3,)
        self.P = np.repeat(np.array([[0.0], [0.0], [-config.kappa_v]])[None], batch, 0)  # (B, 3, 1)
        self.prev_y = np.full((batch, 3), np.nan)
        self.prev_zeta = [None] * batch   # dict of name/id -> value
        self.prev_u = np.zeros(batch)       # the last proposed port
        self.prev_applied = [None] * batch  # the port applied in the step before the last
        self.prev_dist = np.full(batch, np.nan)
        self.m = m

    def targets(self, clr, dist, speed, m_target=None):
        """dy_des = y* - y robot by robot: the clearance target (capped by m_target), the progress
        shortfall and the wanted speed."""
        c = self.cfg
        dy = np.zeros((len(clr), 3))
        for b in range(len(clr)):
            m = c.m_safe if m_target is None else min(m_target[b], c.m_safe)
            dy[b, 0] = min(clr[b] - m, 0.0)
            taper = min(1.0, dist[b] / c.arrive_distance)   # wanted speed and progress taper to the goal
            eps_prog = c.eps_prog * taper
            progress = self.prev_dist[b] - dist[b] if np.isfinite(self.prev_dist[b]) else eps_prog
            dy[b, 1] = -max(eps_prog - progress, 0.0)
            want = max(speed[b], c.v_min * taper) if clr[b] >= m else speed[b]
            dy[b, 2] = -min(want, c.v_max) + speed[b]
        return dy

    def step(self, active_mask, clr, dist, speed, beta, lam, mu, alpha_ids: list, alpha_vals: list, m_target=None,
             port=None):
        """One adaptation step for the robots in ``active_mask``.

        ``alpha_ids[b]`` / ``alpha_vals[b]``: ids and current alpha of robot b's active set I_t.
        Returns new (beta, lam, mu, alpha_vals, port, residual) arrays / lists.
        """
        c = self.cfg
        B, M = self.batch, self.m
        y = np.column_stack([-clr, dist, -speed])
        dy_des = self.targets(clr, dist, speed, m_target)
        P = 3 + M
        J = np.zeros((B, 3, P))
        zeta = np.zeros((B, P))
        mask = np.zeros((B, P), dtype=bool)
        kappa = np.zeros((B, P))
        lo = np.zeros((B, P))
        hi = np.zeros((B, P))
        for b in range(B):
            if not active_mask[b]:
                continue
            ids = list(alpha_ids[b])[:M]
            vals = np.asarray(alpha_vals[b], dtype=np.float64)[:M]
            cur = {"beta": beta[b], "lam": lam[b], "mu": mu[b], **{("a", i): v for i, v in zip(ids, vals)}}
            prev = self.prev_zeta[b]
            if prev is not None and np.all(np.isfinite(self.prev_y[b])):
                keys = [k for k in cur if k in prev]
                dz = np.array([cur[k] - prev[k] for k in keys])
                nz = float(dz @ dz)
                if nz > 1e-12:
                    dyv = y[b] - self.prev_y[b]
                    for k, d in zip(keys, dz):
                        col = dyv * d / (nz + c.eps)
                        if k == "beta":
                            self.J_base[b, :, 0] = c.rho * self.J_base[b, :, 0] + (1 - c.rho) * col
                        elif k == "lam":
                            self.J_base[b, :, 1] = c.rho * self.J_base[b, :, 1] + (1 - c.rho) * col
                        elif k == "mu":
                            self.J_base[b, :, 2] = c.rho * self.J_base[b, :, 2] + (1 - c.rho) * col
                        else:
                            old = self.J_alpha[b].get(k[1], PRIOR_ALPHA)
                            self.J_alpha[b][k[1]] = c.rho * old + (1 - c.rho) * col
            for i in range(3):   # every secant entry stays on its prior's side
                for j in range(3):
                    self.J_base[b, i, j] = _signed(self.J_base[b, i, j], PRIOR_BASE[i, j], c.sign_floor)
                for col in self.J_alpha[b].values():
                    col[i] = _signed(col[i], PRIOR_ALPHA[i], c.sign_floor)
            self.prev_zeta[b] = cur
            J[b, :, 0], J[b, :, 1], J[b, :, 2 + M] = self.J_base[b, :, 0], self.J_base[b, :, 1], self.J_base[b, :, 2]
            zeta[b, 0], zeta[b, 1], zeta[b, 2 + M] = beta[b], lam[b], mu[b]
            mask[b, [0, 1, 2 + M]] = True
            kappa[b, [0, 1, 2 + M]] = [c.kappa_beta, c.kappa_lambda, c.kappa_mu]
            lo[b, [0, 1, 2 + M]] = [c.beta_box[0], c.lambda_box[0], c.mu_box[0]]
            hi[b, [0, 1, 2 + M]] = [c.beta_box[1], c.lambda_box[1], c.mu_box[1]]
            for s, (i, v) in enumerate(zip(ids, vals)):
                J[b, :, 2 + s] = self.J_alpha[b].setdefault(i, PRIOR_ALPHA.copy())
                zeta[b, 2 + s] = v
                mask[b, 2 + s] = True
                kappa[b, 2 + s] = c.kappa_alpha
                lo[b, 2 + s], hi[b, 2 + s] = c.alpha_box
        # Tikhonov least squares on the free columns; a column at its bound that the step pushes
        # further out is dropped and the system solved again
        dz = np.zeros((B, P))
        for b in range(B):
            free = list(np.nonzero(mask[b])[0])
            for _ in range(2):
                Jb = J[b][:, free]
                d = np.linalg.solve(Jb.T @ Jb + c.lambda_zeta * np.eye(len(free)), Jb.T @ dy_des[b])
                out = [k for k, v in zip(free, d) if (zeta[b, k] <= lo[b, k] and v < 0) or (zeta[b, k] >= hi[b, k] and v > 0)]
                dz[b] = 0.0
                dz[b, free] = d
                if not out:
                    break
                free = [k for k in free if k not in out]
        J = J * mask[:, None, :]
        new = np.where(mask, np.clip(zeta + kappa * dz, lo, hi), zeta)
        residual = dy_des - np.einsum("bij,bj->bi", J, dz)
        # port correction: P's secant pairs this dy with the change of the ports applied in the two
        # steps that produced it (eq. 85), then u_{t+1} from the updated P (eqs. 82-84)
        applied = self.prev_u.copy() if port is None else np.asarray(port, dtype=np.float64)
        for b in range(B):
            if not active_mask[b]:
                continue
            if c.secant_port and self.prev_applied[b] is not None and np.all(np.isfinite(self.prev_y[b])):
                du = applied[b] - self.prev_applied[b]
                if abs(du) > 1e-9:
                    tilde = (y[b] - self.prev_y[b]) * du / (du * du + c.eps)
                    self.P[b, :, 0] = c.rho_port * self.P[b, :, 0] + (1 - c.rho_port) * tilde
            if c.secant_port:
                for i in range(3):
                    self.P[b, i, 0] = _signed(self.P[b, i, 0], PRIOR_PORT[i] * c.kappa_v, PORT_SIGN_FLOOR)
            self.prev_applied[b] = applied[b]
        Pm = self.P
        u = np.einsum("bij,bi->bj", Pm, residual)[:, 0] / (np.einsum("bij,bij->b", Pm, Pm) + c.lambda_u)
        u = np.clip(u, -c.u_max, c.u_max)
        u = np.where(active_mask, u, 0.0)
        self.prev_u = np.where(active_mask, u, self.prev_u)
        self.prev_y = np.where(active_mask[:, None], y, self.prev_y)
        self.prev_dist = np.where(active_mask, dist, self.prev_dist)
        out_alpha = [new[b, 2:2 + min(len(alpha_ids[b]), M)] if active_mask[b]
                     else np.asarray(alpha_vals[b], dtype=np.float64) for b in range(B)]
        keep = ~np.asarray(active_mask, dtype=bool)
        beta_new = np.where(keep, beta, new[:, 0])
        lam_new = np.where(keep, lam, new[:, 1])
        mu_new = np.where(keep, mu, new[:, 2 + M])
        return beta_new, lam_new, mu_new, out_alpha, u, residual, dy_des

