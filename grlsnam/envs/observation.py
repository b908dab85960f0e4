"""The deep-RL observation: the meta-policy's E.8 tokens (one builder, ``grlsnam.navigation.meta_policy.
build_tokens``), padded to a fixed count with a mask, as one flat vector.

Layout (``obs_dim(max_tokens)`` floats): obstacle tokens (max_tokens x 5: dx, dy, radius, surface
distance, type; walls first, then the sensed circles nearest first), their mask (max_tokens: 1 for
a token, 0 for padding), the robot token (vx, vy, scale, shape RMS, sensing noise sigma), the
waypoint token and the goal token (dx, dy, distance each). Everything is relative to the robot and
comes from its belief map; every value is clipped to +-OBS_CLIP.
"""

from __future__ import annotations

import numpy as np

from ..navigation.meta_policy import GOAL_FEATURES, OBSTACLE_FEATURES, ROBOT_FEATURES, build_tokens

OBS_CLIP = 10.0


def obs_dim(max_tokens: int) -> int:
    return max_tokens * (OBSTACLE_FEATURES + 1) + ROBOT_FEATURES + 2 * GOAL_FEATURES


def flat_observation(tokens, goal_token, max_tokens: int) -> np.ndarray:
    """The flat vector of E.8 ``tokens`` (their goal token is the waypoint) and the goal token
    (dx, dy, distance); at most ``max_tokens`` obstacle tokens (the first ones: walls, nearest circles)."""
    obstacles = np.zeros((max_tokens, OBSTACLE_FEATURES))
    mask = np.zeros(max_tokens)
    n = min(len(tokens.obstacles), max_tokens)
    obstacles[:n], mask[:n] = tokens.obstacles[:n], 1.0
    out = np.concatenate([obstacles.ravel(), mask, tokens.robot, tokens.goal, np.asarray(goal_token, dtype=np.float64)])
    return np.clip(np.nan_to_num(out, nan=0.0, posinf=OBS_CLIP, neginf=-OBS_CLIP), -OBS_CLIP, OBS_CLIP)


def observation(belief, center, velocity, scale, psi_rms, waypoint, goal, max_tokens: int, radius: float,
                noise_sigma: float = 0.0) -> np.ndarray:
    """One robot's flat observation from what it has sensed (circles within ``radius`` of it)."""
    ids = belief.near(center, radius)
    circles = belief.known[ids] if len(ids) else np.zeros((0, 3))
    tok = build_tokens(center, velocity, scale, psi_rms, waypoint, circles, bounds=belief.scene.bounds,
                       noise_sigma=noise_sigma, max_tokens=max_tokens)
    g = np.asarray(goal, dtype=np.float64) - np.asarray(center, dtype=np.float64)
    return flat_observation(tok, [g[0], g[1], np.linalg.norm(g)], max_tokens)
