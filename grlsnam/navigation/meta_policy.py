"""The meta-policy interface g_xi (paper §3.2, E.2, E.8) and its constant form.

``propose(tokens)`` maps the tokens of one robot to energy weights eta = (beta, lambda,
{alpha_i}), friction mu and a port suggestion u_f. The navigator asks for a proposal at every
stage start and for the alpha of each obstacle when it enters the active set; between
proposals the online adaptation refines the values (so adaptation is never overwritten every
step by a fresh proposal, which would make it void).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..coefficients import BOX, E2_DEFAULTS


OBSTACLE_FEATURES, ROBOT_FEATURES, GOAL_FEATURES = 5, 5, 3
CIRCLE, WALL = 0.0, 1.0          # obstacle token types
WALL_REACH = 2.0                 # m: a world wall nearer than this to the robot centre is a token


@dataclass
class Tokens:
    """E.8: obstacle tokens (rel. position, radius, distance, type), robot token, goal token.

    ``circle_order[j]`` is the index, in the caller's circle list, of the j-th circle token
    (circle tokens come nearest first, after the wall tokens)."""

    obstacles: np.ndarray   # (n, 5): dx, dy, radius, surface distance, type (0 circle, 1 wall)
    robot: np.ndarray       # (5,): vx, vy, scale, shape-offset RMS, sensing noise sigma
    goal: np.ndarray        # (3,): dx, dy, distance
    circle_order: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))

    def circle_alpha(self, alpha, n_circles: int, fill: float = E2_DEFAULTS["alpha"]) -> np.ndarray:
        """Per-token alpha (one per obstacle token) -> alpha of the caller's circles in their own
        order; circles that got no token (beyond a network's cap) get ``fill``."""
        alpha = np.asarray(alpha, dtype=np.float64)
        n = min(len(alpha), len(self.obstacles))
        vals = alpha[:n][self.obstacles[:n, 4] == CIRCLE]
        out = np.full(n_circles, fill)
        k = min(len(vals), len(self.circle_order))
        out[self.circle_order[:k]] = vals[:k]
        return out


@dataclass
class Proposal:
    beta: float
    lam: float
    alpha: np.ndarray       # one per obstacle token
    mu: float
    port: float             # scalar port along the heading to the stage exit

    def clipped(self) -> "Proposal":
        """The proposal in the adaptation's box; a non-finite value becomes E.2's (so no NaN or inf
        from a policy can reach the physics)."""
        def fix(name, v):
            v = np.where(np.isfinite(v), v, E2_DEFAULTS[name])
            return np.clip(v, *BOX[name])

        return Proposal(float(fix("beta", self.beta)), float(fix("lam", self.lam)),
                        fix("alpha", np.asarray(self.alpha, dtype=np.float64)), float(fix("mu", self.mu)),
                        float(fix("port", self.port)))


def wall_points(center, bounds, reach: float = WALL_REACH) -> np.ndarray:
    """Nearest points (k, 2) of the world's four walls (the bounds rectangle) within ``reach``."""
    if bounds is None:
        return np.zeros((0, 2))
    x0, y0, x1, y1 = (float(v) for v in bounds)
    cx, cy = float(center[0]), float(center[1])
    pts = np.array([[x0, cy], [x1, cy], [cx, y0], [cx, y1]])
    d = np.linalg.norm(pts - np.array([cx, cy]), axis=1)
    return pts[d <= reach]


def build_tokens(center, velocity, scale, psi_rms, goal, circles: np.ndarray, bounds=None,
                 noise_sigma: float = 0.0, max_tokens: int | None = None) -> Tokens:
    """The one token builder (E.8) of the navigator and the training dataset.

    Wall tokens first (the world bounds within ``WALL_REACH``: the navigator's physics has the
    walls), then the circles nearest first by surface distance, at most ``max_tokens`` tokens in all
    (the farthest circles are dropped). ``goal`` is the stage exit; ``noise_sigma`` the sensing
    noise level the robot is told (Table 6)."""
    center = np.asarray(center, dtype=np.float64)
    circles = np.asarray(circles, dtype=np.float64).reshape(-1, 3)
    walls = wall_points(center, bounds)
    rel = circles[:, :2] - center
    dist = np.linalg.norm(rel, axis=1) - circles[:, 2]
    order = np.argsort(dist, kind="stable")
    if max_tokens is not None:
        walls = walls[:max_tokens]
        order = order[: max(0, max_tokens - len(walls))]
    w_rel = walls - center
    w_tok = np.column_stack([w_rel, np.zeros(len(walls)), np.linalg.norm(w_rel, axis=1), np.full(len(walls), WALL)])
    c_tok = np.column_stack([rel[order], circles[order, 2], dist[order], np.full(len(order), CIRCLE)])
    g = np.asarray(goal, dtype=np.float64) - center
    robot = np.array([velocity[0], velocity[1], scale, psi_rms, noise_sigma], dtype=np.float64)
    return Tokens(np.vstack([w_tok.reshape(-1, 5), c_tok.reshape(-1, 5)]), robot,
                  np.array([g[0], g[1], np.linalg.norm(g)]), order.astype(np.int64))


def state_tokens(center, p_center, scale, psi, mass_center: float, goal, circles: np.ndarray, bounds=None,
                 noise_sigma: float = 0.0, max_tokens: int | None = None) -> Tokens:
    """:func:`build_tokens` from one robot's ring state: velocity p_center / M_o, shape summary the
    RMS of the shape offsets psi."""
    psi = np.asarray(psi, dtype=np.float64)
    return build_tokens(center, np.asarray(p_center, dtype=np.float64) / mass_center, float(scale),
                        float(np.sqrt(np.mean(psi ** 2))), goal, circles, bounds=bounds, noise_sigma=noise_sigma,
                        max_tokens=max_tokens)


class MetaPolicy:
    """Interface: subclasses return a :class:`Proposal` for one robot's tokens."""

    name = "abstract"

    def propose(self, tokens: Tokens) -> Proposal:  # pragma: no cover - interface
        raise NotImplementedError


@dataclass
class ConstantMetaPolicy(MetaPolicy):
    """E.2: beta 2.0, lambda 1.0, alpha_i 1.5, mu 0.1, u_f 0 (``grlsnam.coefficients.E2_DEFAULTS``)."""

    beta: float = E2_DEFAULTS["beta"]
    lam: float = E2_DEFAULTS["lam"]
    alpha: float = E2_DEFAULTS["alpha"]
    mu: float = E2_DEFAULTS["mu"]
    port: float = E2_DEFAULTS["port"]
    name: str = "constant"

    def propose(self, tokens: Tokens) -> Proposal:
        return Proposal(self.beta, self.lam, np.full(len(tokens.obstacles), float(self.alpha)), self.mu, self.port)
