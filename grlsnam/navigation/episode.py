"""What every method shares about an episode: the E.3 rules (``termination_reason``, ``is_stuck``,
``default_t_max``), the navigator's batched step log (``StepLog``) and the episode record
(``summarize``) that the navigator, the local baselines and the deep-RL environment all write.

Fields: success, termination (success | collision | timeout | stuck | numerical | no-path),
steps, time_s, path_length, min_clearance / mean_clearance (ring boundary to the *true* map),
mapping_ratio, collisions (steps in penetration), contact_events (how many times a contact
began: 0 or 1 when the first contact ends the episode, more with ``through_contact``), smoothness (mean |heading change| per metre),
spl_straight (SPL against the straight line, as the authors' code does), trajectory.
"""

from __future__ import annotations

import numpy as np

from .metrics import trajectory_metrics

TERMINATIONS = ("success", "collision", "timeout", "stuck", "numerical", "no-path")


# defaults every method shares (NavigatorConfig, the local baselines' LocalConfig and through it the
# deep-RL environments read them here): Algorithm 3's cadence and the E.3 termination rules
T_Y = 10               # steps between sensing queries (T_y)
T_F = 5                # steps between re-plan checks and frame-policy updates (T_f)
GOAL_TOLERANCE = 0.05  # m: success when the centre is this close to the goal
STUCK_WINDOW = 50      # steps: the stuck rule looks at this many past positions
STUCK_DISTANCE = 0.01  # m: net displacement over the window below which a robot may be stuck
STUCK_PATH = 0.1       # m: a robot that travelled this far in the stuck window is moving, not stuck

# the E.3 rules in the order they are checked after a step: the first that holds ends the episode
ENDINGS = ("numerical", "collision", "success", "stuck", "timeout")


def termination_reason(numerical, collision, success, stuck, timeout) -> np.ndarray:
    """The E.3 termination every method shares, per robot (scalars or arrays of one shape): the
    first of :data:`ENDINGS` whose condition holds, '' while the episode goes on. (A collision is
    a contact with the *true* map; ``collision=False`` under the paper's through-contact rule.)"""
    conds = np.broadcast_arrays(*(np.asarray(c, dtype=bool) for c in (numerical, collision, success, stuck, timeout)))
    return np.select(conds, ENDINGS, default="")


def is_stuck(window: np.ndarray, distance: float, path: float | None = STUCK_PATH) -> np.ndarray:
    """The stuck rule (E.3) every method shares, on the positions of the last window (W+1, ..., 2):
    net displacement below ``distance`` *and* a travelled path below ``path`` (a ring that U-turns
    after a re-plan, or backs out of a dead end, moves far while its net displacement is small).
    ``path=None``: the net displacement alone (the rule before this one)."""
    w = np.asarray(window, dtype=np.float64)
    net = np.linalg.norm(w[-1] - w[0], axis=-1)
    if path is None:
        return net < distance
    travelled = np.sum(np.linalg.norm(np.diff(w, axis=0), axis=-1), axis=0)
    return (net < distance) & (travelled < path)


def default_t_max(straight: float, dt: float, v_min: float) -> int:
    """The episode length limit (E.3) every method shares: max(2000, 3 x the straight start-goal
    distance / (v_min tau)) steps."""
    return int(max(2000, np.ceil(3 * straight / (v_min * dt))))


# what the conservative advancement of the physics step did and what it is there to prevent, per
# episode (the navigator's prepared step counts them in its outcome kernel; the numpy statement of
# the rule is tests/navigator_step_reference.py's SafetyCount):
# - sensed_penetrations: steps that began outside the sensed world and ended inside it (a sample's
#   sensed clearance < 0). The guarded step makes this impossible: it must be 0.
# - sensed_overlaps: steps that began inside the sensed world, because a map update put an estimate
#   on the ring (new obstacles, or noisy estimates refined); not a step's doing.
# - true_contacts_unsensed: steps in contact with the *true* map while clear of the sensed one: an
#   obstacle not yet sensed, or sensed in the wrong place (the only way left to touch).
# - guarded_steps: steps cut to a fraction eta < 1; min_step_fraction the smallest eta.
SAFETY_FIELDS = ("sensed_penetrations", "sensed_overlaps", "true_contacts_unsensed", "guarded_steps")


LOG_INT_FIELDS = ("t", "stage", "n_known", "n_active")
LOG_OPTIONAL_FIELDS = ("alpha_mean", "hamiltonian", "frame_speed", "f_goal", "f_barrier")   # None where there is no value (NaN / not computed)


class StepLog:
    """The per-step log of B episodes, kept as blocks of (T, B, ...) rows per field (the Python
    loop runs over fields, not robots): :meth:`append_block` adds T steps at once (the navigator's
    log chunk, read back from its kernels); :meth:`episode` cuts out one robot's log as plain lists."""

    FIELDS = ("t", "center", "theta", "scale", "stage", "window", "beta", "lam", "mu", "port", "alpha_mean", "y",
              "residual", "clearance_sensed", "clearance_true", "speed", "f_goal", "f_barrier", "hamiltonian",
              "n_known", "n_active", "frame_speed", "contact")

    def __init__(self, batch: int):
        self.batch = batch
        self.masks = []
        self.rows = {k: [] for k in self.FIELDS}
        self._stacked = None
        self._steps = 0

    def append_block(self, masks, values: dict):
        """T steps at once: ``masks`` (T, B) and every field as a (T, B, ...) float64 array (copied)."""
        self.masks.append(np.array(masks, dtype=bool))
        for k in self.FIELDS:
            self.rows[k].append(np.array(values[k], dtype=np.float64))
        self._steps += len(masks)

    def episode(self, b: int) -> dict:
        if not self.masks:
            return {k: [] for k in self.FIELDS}
        if self._stacked is None or self._stacked["_steps"] != self._steps:
            self._stacked = {k: np.concatenate(v) for k, v in self.rows.items()}
            self._stacked["_mask"] = np.concatenate(self.masks)
            self._stacked["_steps"] = self._steps
        keep = self._stacked["_mask"][:, b]
        out = {}
        for k in self.FIELDS:
            col = self._stacked[k][keep, b]
            if k in LOG_INT_FIELDS:
                out[k] = col.astype(np.int64).tolist()
            elif k in LOG_OPTIONAL_FIELDS:
                obj = col.astype(object)
                obj[~np.isfinite(col)] = None
                out[k] = obj.tolist()
            else:
                out[k] = col.tolist()
        return out


def summarize(scene, method: str, trajectory, clearance_true, termination: str, steps: int, dt: float,
              mapping_ratio: float, contact=None, **extra) -> dict:
    """The episode record; its metrics are :func:`metrics.trajectory_metrics` (``contact``: per
    logged step, optional, see there)."""
    if termination not in TERMINATIONS:
        raise ValueError(f"termination: unknown value {termination!r}")
    traj = np.asarray(trajectory, dtype=np.float64).reshape(-1, 2)
    straight = float(np.linalg.norm(scene.goal - scene.start))
    success = termination == "success"
    m = trajectory_metrics(traj, clearance_true, contact, termination, straight)
    rec = {   # the record's field order (episodes.jsonl) as it has always been
        "scene": scene.name, "method": method, "success": bool(success), "termination": termination,
        "steps": int(steps), "time_s": float(steps * dt), "path_length": m["path_length"],
        "min_clearance": m["min_clearance"], "mean_clearance": m["mean_clearance"],
        "mapping_ratio": float(mapping_ratio), "collisions": m["collisions"], "contact_events": m["contact_events"],
        "smoothness": m["smoothness"], "spl_straight": m["spl_straight"],
        "straight_length": straight, "trajectory": traj.tolist(),
    }
    rec.update(extra)
    return rec
