"""The deep-RL observation: the meta-policy's E.8 tokens (one builder, ``grlsnam.navigation.meta_policy.
build_tokens``), padded to a fixed count with a mask, as one flat vector.

Layout (``obs_dim(max_tokens)`` floats; :func:`observation_layout` is the index table, built from
the same field lists as :func:`flat_observation`): obstacle tokens (max_tokens x 5: dx, dy, radius,
surface distance, type; walls first, then the sensed circles nearest first), their mask (max_tokens:
1 for a token, 0 for padding), the robot token (vx, vy, scale, shape RMS, sensing noise sigma), the
waypoint token and the goal token (dx, dy, distance each). Everything is relative to the robot and
comes from its belief map; every value is clipped to +-OBS_CLIP.
"""

from __future__ import annotations

import numpy as np

from ..navigation.meta_policy import GOAL_FEATURES, OBSTACLE_FEATURES, ROBOT_FEATURES, build_tokens

OBS_CLIP = 10.0

# the fields of each token, in the order build_tokens writes them (grlsnam.navigation.meta_policy)
OBSTACLE_FIELDS = (("dx", "x of the circle's centre (a wall: its nearest point) relative to the robot centre (m)"),
                   ("dy", "y of the same point relative to the robot centre (m)"),
                   ("radius", "circle radius (m; 0 for a wall)"),
                   ("distance", "distance from the robot centre to the obstacle's surface (m)"),
                   ("type", "0 a sensed circle, 1 a world wall"))
ROBOT_FIELDS = (("vx", "robot velocity x (m/s)"), ("vy", "robot velocity y (m/s)"),
                ("scale", "ring scale (1 at rest; always 1 for the rigid kin/dyn disc)"),
                ("shape_rms", "RMS of the ring's shape offsets (0 for the rigid disc)"),
                ("noise_sigma", "the sensing noise sigma the robot is told (m)"))
GOAL_FIELDS = (("dx", "x relative to the robot centre (m)"), ("dy", "y relative to the robot centre (m)"),
               ("distance", "Euclidean distance from the robot centre (m)"))
if (len(OBSTACLE_FIELDS), len(ROBOT_FIELDS), len(GOAL_FIELDS)) != (OBSTACLE_FEATURES, ROBOT_FEATURES, GOAL_FEATURES):
    raise AssertionError("observation field lists disagree with the token sizes of grlsnam.navigation.meta_policy")


def obs_dim(max_tokens: int) -> int:
    return max_tokens * (OBSTACLE_FEATURES + 1) + ROBOT_FEATURES + 2 * GOAL_FEATURES


def observation_layout(max_tokens: int) -> list[tuple[int, int, str, str]]:
    """The index table of the flat observation: ``(start, stop, name, meaning)`` rows, indices
    ``start .. stop - 1``, in order, covering ``0 .. obs_dim(max_tokens) - 1`` once. Obstacle token
    k is one row of ``OBSTACLE_FEATURES`` values (its fields in ``OBSTACLE_FIELDS`` order); the mask
    one row of ``max_tokens``; every robot, waypoint and goal value a row of its own."""
    rows, i = [], 0
    fields = ", ".join(name for name, _ in OBSTACLE_FIELDS)
    for k in range(max_tokens):
        rows.append((i, i + OBSTACLE_FEATURES, f"obstacle[{k}]",
                     f"obstacle token {k}: {fields}" if k else
                     f"obstacle token 0 (tokens: walls first, then the sensed circles nearest first; a padding "
                     f"token is all 0): {fields}"))
        i += OBSTACLE_FEATURES
    rows.append((i, i + max_tokens, f"mask[0..{max_tokens - 1}]",
                 f"index {i} + k: 1 if obstacle token k is present, 0 if it is padding"))
    i += max_tokens
    for prefix, what, fields_ in (("robot", "robot token", ROBOT_FIELDS),
                                  ("waypoint", "the stage waypoint", GOAL_FIELDS),
                                  ("goal", "the goal", GOAL_FIELDS)):
        for name, meaning in fields_:
            rows.append((i, i + 1, f"{prefix}.{name}", f"{what}: {meaning}" if prefix != "robot" else meaning))
            i += 1
    if i != obs_dim(max_tokens):
        raise AssertionError(f"observation layout covers {i} values, obs_dim is {obs_dim(max_tokens)}")
    return rows


def observation_names(max_tokens: int) -> list[str]:
    """One name per observation index (``obstacle[3].radius``, ``mask[3]``, ``goal.distance``, ...)."""
    names = []
    for start, stop, name, _ in observation_layout(max_tokens):
        if name.startswith("obstacle["):
            names += [f"{name}.{field}" for field, _ in OBSTACLE_FIELDS]
        elif name.startswith("mask["):
            names += [f"mask[{k}]" for k in range(stop - start)]
        else:
            names.append(name)
    return names


def observation_table(max_tokens: int = 16) -> str:
    """:func:`observation_layout` as a Markdown table (the one in docs/deep-rl.md)."""
    lines = ["| index | name | meaning |", "|---|---|---|"]
    for start, stop, name, meaning in observation_layout(max_tokens):
        idx = str(start) if stop == start + 1 else f"{start}–{stop - 1}"
        lines.append(f"| {idx} | `{name}` | {meaning} |")
    lines += ["", "Obstacle token fields, in order: " + "; ".join(f"`{n}` {m}" for n, m in OBSTACLE_FIELDS) + "."]
    return "\n".join(lines)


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
