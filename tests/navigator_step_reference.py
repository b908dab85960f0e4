"""The numpy navigator step that the prepared step replaced, kept as the tests' reference oracle
(tests/test_prepared_step.py), as tests/secant_reference.py keeps the first adaptation loop:
the active set and the adaptation call of the navigator's former ``_adapt``, the E.3 outcome of
its former ``_terminate_and_log`` and the safety counts (``SafetyCount``)."""

from __future__ import annotations

import numpy as np

from grlsnam.navigation.episode import is_stuck, termination_reason


class SafetyCount:
    """Per robot, what the conservative advancement of the physics step did and what it is there to
    prevent (written into the episode record by :meth:`record`):

    - ``sensed_penetrations``: steps that began outside the sensed world and ended inside it
      (a sample's sensed clearance < 0). The guarded step makes this impossible: it must be 0.
    - ``sensed_overlaps``: steps that began inside the sensed world, because a map update put an
      estimate on the ring (new obstacles, or noisy estimates refined); not a step's doing.
    - ``true_contacts_unsensed``: steps in contact with the *true* map while clear of the sensed
      one: an obstacle not yet sensed, or sensed in the wrong place (the only way left to touch).
    - ``guarded_steps``: steps cut to a fraction eta < 1; ``min_step_fraction`` the smallest eta.
    """

    def __init__(self, batch: int):
        self.penetrations = np.zeros(batch, dtype=np.int64)
        self.overlaps = np.zeros(batch, dtype=np.int64)
        self.unsensed = np.zeros(batch, dtype=np.int64)
        self.guarded = np.zeros(batch, dtype=np.int64)
        self.min_eta = np.ones(batch)

    def add(self, active, eta, start_gap, clear_sensed, contact):
        """One step of the robots in ``active``: its fractions, the start's and the end's sensed
        clearance, and whether it ended in a true-map contact."""
        a = np.asarray(active, dtype=bool)
        self.penetrations += a & (start_gap > 0) & (clear_sensed < 0)
        self.overlaps += a & (start_gap <= 0)
        self.unsensed += a & contact & (clear_sensed >= 0)
        self.guarded += a & (eta < 1)
        self.min_eta = np.where(a, np.minimum(self.min_eta, eta), self.min_eta)

    def record(self, b: int) -> dict:
        return {"sensed_penetrations": int(self.penetrations[b]), "sensed_overlaps": int(self.overlaps[b]),
                "true_contacts_unsensed": int(self.unsensed[b]), "guarded_steps": int(self.guarded[b]),
                "min_step_fraction": float(self.min_eta[b])}


def active_set(slot_ids, slot_circles, center, scale, extent0, dhat, m):
    """I_t: slot obstacles within d_hat of the ring, nearest first, at most m, -1 padded (B, m)."""
    sc = slot_circles
    gap = np.linalg.norm(sc[:, :, :2] - center[:, None, :], axis=2) - sc[:, :, 2] - (scale * extent0)[:, None]
    gap = np.where((slot_ids >= 0) & (gap <= dhat), gap, np.inf)
    order = np.argsort(gap, axis=1, kind="stable")[:, :m]
    near = np.isfinite(np.take_along_axis(gap, order, axis=1))
    ids = np.where(near, np.take_along_axis(slot_ids, order, axis=1), -1)
    if ids.shape[1] < m:
        ids = np.pad(ids, ((0, 0), (0, m - ids.shape[1])), constant_values=-1)
    return ids


def contact(clear_true, truth_circles, centers, occupancies):
    """A sample in a true obstacle, or the centre inside one (a ring wrapped round it)."""
    d = np.linalg.norm(truth_circles[:, :, :2] - centers[:, None, :], axis=2) - truth_circles[:, :, 2]
    inside = np.any(d < 0, axis=1)
    for b, occ in enumerate(occupancies):
        if occ is not None:
            inside[b] |= bool(occ.occupied_at(centers[b])[0])
    return (clear_true < 0) | inside


def termination(numerical, contact_now, dist, history, t, t_max, cfg):
    """The E.3 ending of each robot after step t ('' while it goes on); ``history`` the last
    stuck_window + 1 centres, newest first."""
    stuck = (t > cfg.stuck_window) & is_stuck(history, cfg.stuck_distance, cfg.stuck_path)
    return termination_reason(numerical, contact_now & (not cfg.through_contact), dist < cfg.goal_tolerance,
                              stuck, np.full(len(dist), t >= t_max))
