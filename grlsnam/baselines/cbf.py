"""Staged control-barrier-function filter: a nominal velocity towards the waypoint, filtered by
the QP  min ||u - u_nom||^2 + rho s^2  s.t.  grad h_i . u + gamma h_i + s >= 0 (every sensed
obstacle near the robot, h_i = d_i - r - margin less the braking distance of the current approach
speed, :func:`braking_barrier`), |u_x|, |u_y| <= v_max, s >= 0, solved with OSQP.
The slack makes an infeasible QP degrade gracefully (logged as ``slack`` > 0); a solver failure
brakes (u = 0) and is logged, never raised."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import osqp
from scipy import sparse

from .local import Controller


@dataclass
class CBFController(Controller):
    k_nom: float = 1.5
    gamma: float = 5.0         # chosen by python -m eval.studies.tune_baselines (docs/baselines.md)
    rho: float = 1e4
    margin: float = 0.02
    sense_radius: float = 1.0
    v_max: float = 0.8
    name: str = "cbf"

    def control(self, x, v, waypoint, goal, world, dt):
        u_nom = self.k_nom * (waypoint - x)
        n = np.linalg.norm(u_nom)
        if n > self.v_max:
            u_nom *= self.v_max / n
        d, g = world.obstacles(x, self.body + self.sense_radius)
        h = braking_barrier(d - self.body - self.margin, g, v, self.a_max)
        u, slack, status = solve_cbf_qp(u_nom, h, g, self.gamma, self.rho, self.v_max)
        return u, {"h": h.tolist(), "grad": g.tolist(), "slack": slack, "status": status,
                   "u": u.tolist(), "gamma": self.gamma}


def braking_barrier(h, grad, v, a_max: float):
    """h_i minus the braking distance of the current approach speed towards obstacle i,
    max(0, -grad_i . v)^2 / (2 a_max): the loop turns a command into a velocity at most a_max dt
    per step, so a barrier on the distance alone lets a robot arriving at speed overshoot it."""
    if not np.isfinite(a_max) or len(h) == 0:
        return h
    approach = np.maximum(0.0, -(grad @ np.asarray(v, dtype=np.float64)))
    return h - approach ** 2 / (2.0 * a_max)


def solve_cbf_qp(u_nom, h, grad, gamma, rho, v_max):
    """Returns (u, slack, status). Variables z = (u_x, u_y, s)."""
    m = len(h)
    P = sparse.csc_matrix(np.diag([2.0, 2.0, 2.0 * rho]))
    q = np.array([-2.0 * u_nom[0], -2.0 * u_nom[1], 0.0])
    rows = [np.column_stack([grad, np.ones(m)])] if m else []
    rows.append(np.array([[1.0, 0, 0], [0, 1.0, 0], [0, 0, 1.0]]))
    A = sparse.csc_matrix(np.vstack(rows))
    lo = np.concatenate([-gamma * h, [-v_max, -v_max, 0.0]])
    hi = np.concatenate([np.full(m, np.inf), [v_max, v_max, np.inf]])
    solver = osqp.OSQP()
    solver.setup(P, q, A, lo, hi, verbose=False, eps_abs=1e-6, eps_rel=1e-6, polish=False, max_iter=20000)
    res = solver.solve(raise_error=False)
    status = str(res.info.status)
    if res.x is None or not np.all(np.isfinite(res.x)) or "solved" not in status.lower():
        return np.zeros(2), float("nan"), status
    return res.x[:2].copy(), float(max(res.x[2], 0.0)), status
