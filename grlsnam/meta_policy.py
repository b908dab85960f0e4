"""The meta-policy interface g_xi (paper §3.2, E.2, E.8) and its constant form.

``propose(tokens)`` maps the tokens of one robot to energy weights eta = (beta, lambda,
{alpha_i}), friction mu and a port suggestion u_f. The navigator asks for a proposal at every
stage start and for the alpha of each obstacle when it enters the active set; between
proposals the online adaptation refines the values (so adaptation is never overwritten every
step by a fresh proposal, which would make it void).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass
class Tokens:
    """E.8: obstacle tokens (rel. position, radius, distance, type), robot token, goal token."""

    obstacles: np.ndarray   # (n, 5): dx, dy, radius, surface distance, type (0 circle, 1 raster)
    robot: np.ndarray       # (4,): vx, vy, scale, shape-offset RMS
    goal: np.ndarray        # (3,): dx, dy, distance


@dataclass
class Proposal:
    beta: float
    lam: float
    alpha: np.ndarray       # one per obstacle token
    mu: float
    port: float             # scalar port along the heading to the stage exit


def build_tokens(center, velocity, scale, psi_rms, goal, circles: np.ndarray) -> Tokens:
    rel = circles[:, :2] - center if len(circles) else np.zeros((0, 2))
    dist = np.linalg.norm(rel, axis=1) - circles[:, 2] if len(circles) else np.zeros(0)
    obs = np.column_stack([rel, circles[:, 2] if len(circles) else np.zeros(0), dist, np.zeros(len(dist))])
    g = np.asarray(goal) - center
    return Tokens(obs.reshape(-1, 5), np.array([velocity[0], velocity[1], scale, psi_rms]),
                  np.array([g[0], g[1], np.linalg.norm(g)]))


class MetaPolicy:
    """Interface: subclasses return a :class:`Proposal` for one robot's tokens."""

    name = "abstract"

    def propose(self, tokens: Tokens) -> Proposal:  # pragma: no cover - interface
        raise NotImplementedError


@dataclass
class ConstantMetaPolicy(MetaPolicy):
    """E.2: beta 2.0, lambda 1.0, alpha_i 1.5, mu 0.1, u_f 0."""

    beta: float = 2.0
    lam: float = 1.0
    alpha: float = 1.5
    mu: float = 0.1
    port: float = 0.0
    name: str = "constant"

    def propose(self, tokens: Tokens) -> Proposal:
        return Proposal(self.beta, self.lam, np.full(len(tokens.obstacles), self.alpha), self.mu, self.port)
