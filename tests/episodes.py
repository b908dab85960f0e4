"""What holds for every episode, whatever its trajectory: the tests' checks of an episode record.

An episode is chaotic (docs/evaluation.md, "How much one episode tells"): one ulp at the start changes almost
every episode's steps and clearance and can flip an ending, so another CPU, BLAS or Warp build may end some
episodes differently. Tests therefore
assert that a record is consistent with its own trajectory (this module), endings that the
scenario itself forces, or statistics over several starts with a margin (:func:`jittered`).
``pytest --start-offset 1e-6,1e-6`` (tests/conftest.py) runs the suite from moved starts.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from grlsnam.navigation.episode import GOAL_TOLERANCE, STUCK_DISTANCE, STUCK_PATH, STUCK_WINDOW, is_stuck
from grlsnam.world.generators import START_MARGIN
from grlsnam.world.scene import Scene

ULP_SLACK = 1e-9   # m: a distance computed in another order than the episode's own test


def jittered(scene: Scene, n: int, radius: float = 1e-3, seed: int = 0) -> list[Scene]:
    """``n`` copies of ``scene`` whose starts are moved up to ``radius`` m (the first one: not
    moved), each kept at least START_MARGIN clear: a millimetre is nothing to the scene and
    everything to a chaotic episode, so their endings sample what other machines may see."""
    rng = np.random.default_rng([seed, 91])
    out = [scene]
    while len(out) < n:
        p = scene.start + rng.uniform(-radius, radius, 2)
        if scene.clearance(p)[0] - scene.start_radius > START_MARGIN:
            out.append(dataclasses.replace(scene, start=p, meta=dict(scene.meta)))
    return out


def check_ending(ep: dict, scene: Scene, goal_tolerance: float = GOAL_TOLERANCE, t_max: int | None = None,
                 stuck_window: int = STUCK_WINDOW, stuck_distance: float = STUCK_DISTANCE,
                 stuck_path: float | None = STUCK_PATH, through_contact: bool = False) -> None:
    """Any method's record (navigator, local baselines, deep-RL environments) against its own
    trajectory: it starts at the scene's start, is finite, success is the termination
    ``success`` and means the final centre is within the goal tolerance, an episode that ended
    stuck or by the time limit is not there (arrival is checked first), stuck means the rule
    held on the last window, a timeout took t_max steps, a collision is in the contact fields,
    a run without a collision ending has none (unless it went on through contact), and nothing
    ever went through an obstacle it had sensed."""
    term = ep["termination"]
    traj = np.asarray(ep["trajectory"], dtype=np.float64).reshape(-1, 2)
    assert np.array_equal(traj[0], scene.start), (traj[0], scene.start)
    if term != "numerical":
        assert np.all(np.isfinite(traj)), "a non-numerical episode has a finite trajectory"
    assert ep["success"] == (term == "success")
    d = float(np.linalg.norm(traj[-1] - scene.goal))
    if term == "success":
        assert d < goal_tolerance + ULP_SLACK, (term, d)
    if term in ("stuck", "timeout"):
        assert d >= goal_tolerance - ULP_SLACK, (term, d)
    if term == "stuck":
        assert ep["steps"] > stuck_window
        window = traj[-1 - stuck_window:]
        assert len(window) == stuck_window + 1 and is_stuck(window, stuck_distance + ULP_SLACK,
                                                            None if stuck_path is None else stuck_path + ULP_SLACK)
    if t_max is not None:
        assert 1 <= ep["steps"] <= t_max
        if term == "timeout":
            assert ep["steps"] == t_max
    if term == "collision":
        assert ep["collisions"] >= 1 and ep["contact_events"] >= 1 and ep["min_clearance"] <= 0
    elif not through_contact:
        assert ep["collisions"] == 0 and ep["contact_events"] == 0
    if term != "numerical" and len(traj) > 1:
        assert ep["path_length"] == pytest.approx(np.sum(np.linalg.norm(np.diff(traj, axis=0), axis=1)))
    # the physics' guard: the ring never crosses an obstacle it has sensed (the field comes with it)
    assert ep.get("sensed_penetrations", 0) == 0, ep.get("sensed_penetrations")


def check_navigator_episode(ep: dict, scene: Scene, config=None) -> None:
    """:func:`check_ending` with the navigator's configuration, and its step log: one row per
    step (``log_every`` 1), the trajectory is the start and the logged centres, a contact flag
    wherever the true clearance is negative, collisions count the contact steps."""
    from grlsnam.navigation.navigator import NavigatorConfig

    cfg = config or NavigatorConfig()
    check_ending(ep, scene, cfg.goal_tolerance, ep["config"]["t_max"], cfg.stuck_window, cfg.stuck_distance,
                 cfg.stuck_path, cfg.through_contact)
    log = ep["log"]
    traj = np.asarray(ep["trajectory"], dtype=np.float64).reshape(-1, 2)
    if cfg.log_every == 1:
        assert log["t"] == list(range(1, ep["steps"] + 1))
        assert len(traj) == ep["steps"] + 1
        assert np.array_equal(traj[1:], np.asarray(log["center"], dtype=np.float64).reshape(-1, 2))
    contact = np.asarray(log["contact"], dtype=np.float64) > 0.5
    clear = np.asarray(log["clearance_true"], dtype=np.float64)
    assert np.all(contact[clear < 0]), "a negative true clearance is a contact"
    assert ep["collisions"] == max(int(contact.sum()), int(ep["termination"] == "collision"))
    if ep["termination"] == "collision":
        assert contact[-1], "the step that ended in a collision is in contact"
    if ep["termination"] != "numerical":
        assert np.all(np.isfinite(np.asarray(log["scale"], dtype=np.float64)))
        assert np.all(np.isfinite(clear)) and ep["min_clearance"] <= clear.min() + ULP_SLACK

