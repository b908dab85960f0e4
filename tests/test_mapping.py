"""How the belief map keeps noisy detections (grlsnam.navigation.sensing.MapUncertainty)."""

import numpy as np
import pytest
from scipy.spatial import cKDTree

from grlsnam.errors import GrlsnamInputError
from grlsnam.world.scene import Scene
from grlsnam.navigation.sensing import BeliefMap, MapUncertainty, SensingNoise, _polygon_distance


def _scene(circles):
    return Scene("s", [0, 0, 4, 4], [0.5, 0.5], [3.5, 3.5], np.array(circles, dtype=float))


def _disc(c, r, k=64):
    a = np.linspace(0, 2 * np.pi, k, endpoint=False)
    return np.asarray(c, float) + r * np.stack([np.cos(a), np.sin(a)], 1)


def test_polygon_distance_known_answers():
    square = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])
    pts = np.array([[0.5, 0.5], [0.5, 0.9], [2.0, 0.5], [2.0, 2.0], [-0.5, 0.5]])
    d, inside = _polygon_distance(pts, square)
    np.testing.assert_allclose(d, [0.5, 0.1, 1.0, np.sqrt(2.0), 0.5], atol=1e-12)
    assert inside.tolist() == [True, True, False, False, False]


def test_an_estimate_grows_by_its_standard_error_and_the_growth_shrinks():
    noise = SensingNoise(position_sigma=0.1, radius_error=0.1)
    sc = _scene([[2.0, 2.0, 0.3]])
    assert MapUncertainty().inflation == 0.0   # off by default (docs/navigator.md: it closes gaps)
    grown = BeliefMap(sc, noise, np.random.default_rng(4), MapUncertainty(inflation=1.0))
    plain = BeliefMap(sc, noise, np.random.default_rng(4), MapUncertainty.off())
    growth = []
    for _ in range(30):
        for bm in (grown, plain):
            bm.sense(np.array([2.0, 2.0]), 0.8)
        n = grown._obs_n[0]
        mean_r = plain.known[0, 2]   # the plain map is the running mean of the same observations
        np.testing.assert_allclose(grown.known[0, :2], plain.known[0, :2])
        expected = np.sqrt(0.1 ** 2 + (0.1 * mean_r) ** 2 / 3) / np.sqrt(n)
        np.testing.assert_allclose(grown.known[0, 2] - mean_r, expected, rtol=1e-12)
        growth.append(grown.known[0, 2] - mean_r)
    assert np.all(np.diff(growth) < 0) and growth[0] > 0.09 and growth[-1] < 0.02


def test_the_robots_body_is_free_space():
    """An estimate never reaches into the ring's body (it keeps free_margin * sigma off it), and a
    detection whose centre falls inside the body is not taken."""
    sigma, body = 0.15, _disc([2.0, 2.0], 0.35)
    sc = _scene([[2.0, 2.5, 0.1], [2.5, 2.0, 0.12], [1.5, 1.6, 0.1]])   # 0.05-0.08 m off the body
    taken = 0
    for seed in range(40):
        bm = BeliefMap(sc, SensingNoise(position_sigma=sigma), np.random.default_rng(seed))
        bm.sense(np.array([2.0, 2.0]), 1.0, robot=(np.array([2.0, 2.0]), 0.35, body))
        if not len(bm.known):
            continue
        taken += len(bm.known)
        d, inside = _polygon_distance(bm.known[:, :2], body)
        assert not inside.any()
        live = ~bm.in_body
        assert np.all(d[live] - bm.known[live, 2] >= 0.5 * sigma - 1e-9)
        # a row with < 2 cm of room is out of the map for this query (not clipped to a sliver)
        assert np.all(d[~live] - 0.5 * sigma < 0.02)
        assert set(bm.near(np.array([2.0, 2.0]), 1.0).tolist()) == set(np.nonzero(live)[0].tolist())
    assert 40 <= taken < 120, "some detections fell inside the body and were dropped"
    # the same draws without the rule: estimates overlap the body
    overlaps = 0
    for seed in range(40):
        bm = BeliefMap(sc, SensingNoise(position_sigma=sigma), np.random.default_rng(seed), MapUncertainty.off())
        bm.sense(np.array([2.0, 2.0]), 1.0, robot=(np.array([2.0, 2.0]), 0.35, body))
        d, inside = _polygon_distance(bm.known[:, :2], body)
        overlaps += int(np.sum(inside | (d < bm.known[:, 2])))
    assert overlaps > 5


def test_false_positives_are_retracted_and_true_circles_stay():
    noise = SensingNoise(position_sigma=0.02, miss_probability=0.1, false_positive_rate=2.0)
    bm = BeliefMap(_scene([[2.0, 2.0, 0.2]]), noise, np.random.default_rng(2))
    centre, half, k = np.array([2.0, 2.0]), 0.8, MapUncertainty().retract_after
    rows_before = []
    for _ in range(40):
        rows_before.append(len(bm.known))
        bm.sense(centre, half, robot=(np.array([0.6, 0.6]), 0.1))
    ids = np.array(bm.known_ids)
    true_row = int(np.nonzero(ids == 0)[0][0])
    assert not bm.retracted[true_row]
    old_fp = np.nonzero(ids == -1)[0]
    old_fp = old_fp[old_fp < rows_before[-k]]
    inner = np.all(np.abs(bm.known[old_fp, :2] - centre) <= half - 3 * bm._standard_error(old_fp)[:, None], axis=1)
    assert inner.sum() > 30 and bm.retracted[old_fp[inner]].all()
    visible = bm.near(centre, 0.3)
    assert true_row in visible.tolist() and not np.isin(visible, old_fp[inner]).any()
    # the planners' circles: a retracted row has radius 0, the indices stay
    circles = bm.map_circles()
    assert len(circles) == len(bm.known) and np.all(circles[bm.retracted, 2] == 0)
    assert circles[true_row, 2] == bm.known[true_row, 2] > 0


def test_a_retracted_true_circle_comes_back_when_seen_again():
    bm = BeliefMap(_scene([[2.0, 2.0, 0.2]]), SensingNoise(miss_probability=0.7), np.random.default_rng(0))
    states = []
    for _ in range(60):
        bm.sense(np.array([2.0, 2.0]), 0.8)
        if len(bm.known):
            states.append(bool(bm.retracted[0]))
    assert True in states and False in states[states.index(True):], "retracted, then restored"


def test_every_rule_is_inactive_without_noise():
    sc = _scene([[2.0, 2.36, 0.1], [2.4, 1.0, 0.3]])
    body = _disc([2.0, 2.0], 0.25)   # the first circle is 0.01 m off the body
    bm = BeliefMap(sc, SensingNoise(), np.random.default_rng(0))
    for _ in range(10):
        bm.sense(np.array([2.0, 2.0]), 1.2, robot=(np.array([2.0, 2.0]), 0.25, body))
    assert np.array_equal(bm.known, sc.obstacles) and not bm.retracted.any()
    assert bm.map_circles() is bm.known


@pytest.mark.parametrize("field,value", [("inflation", -1.0), ("free_margin", float("nan")), ("retract_after", 0)])
def test_bad_mapping_settings_name_the_field(field, value):
    with pytest.raises(GrlsnamInputError, match=f"mapping.{field}"):
        MapUncertainty(**{field: value})


def test_rows_match_their_true_circles_through_drops_refines_and_a_moving_body():
    """Several circles, detections dropped inside the body and sensed again, refines, a ring that
    moves past them: every row stays the estimate of its own true circle, and a row hidden while
    the body is on it comes back when the body has moved on."""
    circles = [[1.0 + 0.45 * i, 2.0 + 0.3 * (i % 2), 0.12] for i in range(6)]
    sigma = 0.12
    bm = BeliefMap(_scene(circles), SensingNoise(position_sigma=sigma, miss_probability=0.1), np.random.default_rng(7))
    hidden_once = set()
    for t in range(120):
        c = np.array([0.6 + 3.0 * t / 119, 1.75])
        body = _disc(c, 0.3)
        bm.sense(c, 0.9, robot=(c, 0.3, body))
        ids = np.array(bm.known_ids)
        for i, row in bm._row_of_true.items():
            assert ids[row] == i
        mean = bm._obs_sum / bm._obs_n[:, None]
        true = np.array(circles)[ids]
        assert np.all(np.linalg.norm(mean[:, :2] - true[:, :2], axis=1) < 5 * sigma)
        hidden_once |= set(np.nonzero(bm.in_body)[0].tolist())
    assert len(bm.known) == 6 and hidden_once, "the ring passed close enough to hide some row"
    assert not bm.in_body.any(), "hidden rows come back once the body is past them"


def test_rows_added_this_query_are_not_counted_as_unseen():
    """With retract_after = 1, a false positive counted as 'looked at, not seen' in the query that
    made it would be retracted at once."""
    noise = SensingNoise(false_positive_rate=4.0)
    bm = BeliefMap(_scene([[3.6, 3.6, 0.1]]), noise, np.random.default_rng(3), MapUncertainty(retract_after=1))
    bm.sense(np.array([2.0, 2.0]), 0.8)
    n0 = len(bm.known)
    assert n0 > 0 and not bm.retracted.any()
    bm.sense(np.array([2.0, 2.0]), 0.8)
    inner = np.all(np.abs(bm.known[:n0, :2] - 2.0) <= 0.8 - 3 * bm._standard_error(np.arange(n0))[:, None], axis=1)
    assert bm.retracted[:n0][inner].all() and not bm.retracted[n0:].any()


def test_a_retracted_phantom_on_the_path_makes_the_planner_replan():
    from grlsnam.navigation.stages import StageManager

    sc = Scene("s", [0, 0, 6, 4], [0.5, 2.0], [5.5, 2.0], np.zeros((0, 3)))
    bm = BeliefMap(sc, SensingNoise(miss_probability=0.01), np.random.default_rng(0))
    bm.known_ids += [-1]
    bm._append(np.array([[2.5, 2.0, 0.5]]))   # a phantom across the straight way
    bm.tree = cKDTree(bm.known[:, :2])
    sm = StageManager(bm, sc.goal, 0.35, 0.175)
    st, _ = sm.update(sc.start)
    around = np.abs(st.path[:, 1] - 2.0).max()
    assert around > 0.5, "the first plan goes round the phantom"
    for _ in range(4):
        bm.sense(np.array([2.5, 2.0]), 0.9)
    assert bm.retracted[0] and bm.removals == 1
    st, _ = sm.update(sc.start)
    assert sm.replans == 1 and np.abs(st.path[:, 1] - 2.0).max() < 0.1, "re-planned straight through"


def test_the_navigator_without_noise_is_the_same_with_or_without_the_rules():
    from grlsnam.world.families import family_scenes
    from grlsnam.navigation.navigator import NavigatorConfig, navigate

    scenes = family_scenes("train", 2, generators=["clutter", "gates"], start=3000)
    a = navigate(scenes, NavigatorConfig(t_max=150))
    b = navigate(scenes, NavigatorConfig(t_max=150, mapping=MapUncertainty.off()))
    for x, y in zip(a, b):
        np.testing.assert_array_equal(x["trajectory"], y["trajectory"])
        assert x["log"]["alpha_mean"] == y["log"]["alpha_mean"]


def test_a_gate_closed_by_a_phantom_gives_a_tentative_path_through_it():
    """Under noise, a known map with no way through (a phantom seen once fills the only gate) is
    planned again without the circles seen once: a tentative path through the gate, re-planned at
    the next change of the map; once the phantom is retracted the plan is a plain one. A circle
    seen twice is never dropped, and without noise the same map has no path (straight at the goal)."""
    from grlsnam.demo import doorway_scene
    from grlsnam.navigation.stages import StageConfig, StageManager

    sc = doorway_scene(gap=0.5)
    for noise, tentative in [(SensingNoise(position_sigma=0.02), True), (SensingNoise(), False)]:
        bm = BeliefMap(sc, noise, np.random.default_rng(0))
        for _ in range(3):   # the whole wall in view, every circle re-measured at each look
            bm.sense(np.array([1.2, 1.2]), 1.6)
        assert len(bm.known) == len(sc.obstacles)
        if noise.active:
            assert not bm.seen_once().any()
        else:
            assert bm.seen_once() is None
        bm.known_ids += [-1]
        bm._append(np.array([[2.2, 1.2, 0.3]]))   # a phantom filling the gate
        bm.tree = cKDTree(bm.known[:, :2])
        off = StageManager(bm, sc.goal, 0.35, 0.175, StageConfig(tentative_plans=False)).update(sc.start)[0]
        assert not off.feasible and not off.tentative   # the switch: the rule off, no path
        sm = StageManager(bm, sc.goal, 0.35, 0.175)
        st, _ = sm.update(sc.start)
        assert st.tentative is tentative and st.feasible is tentative
        if not tentative:
            assert len(st.path) == 2   # no path: straight at the goal
            continue
        through = st.path[np.argmin(np.abs(st.path[:, 0] - 2.2))]
        assert abs(through[1] - 1.2) < 0.15, "the tentative path runs through the gate"
        # a change far from the path (circles 1.2 m off it re-measured), no removal: a plain stage
        # would keep its plan, a tentative one re-plans
        v0 = bm.version
        bm.sense(np.array([2.2, 2.5]), 0.3)
        assert bm.version > v0 and bm.removals == 0
        st, _ = sm.update(sc.start, allow_replan=True)
        assert sm.replans == 1 and st.tentative
        for _ in range(4):   # looks at the phantom without detecting it: retracted
            bm.sense(np.array([1.6, 1.2]), 1.0)
        assert bm.retracted[-1]
        st, changed = sm.update(sc.start, allow_replan=True)
        assert sm.replans == 2 and st.feasible and not st.tentative
    bm = BeliefMap(sc, SensingNoise(position_sigma=0.02), np.random.default_rng(0))
    for _ in range(3):
        bm.sense(np.array([1.2, 1.2]), 1.6)
    bm.known_ids += [-1]
    bm._append(np.array([[2.2, 1.2, 0.3]]))
    bm._obs_n[-1] = 2   # the same blocker seen twice: trusted, so no path at all
    bm.tree = cKDTree(bm.known[:, :2])
    st, _ = StageManager(bm, sc.goal, 0.35, 0.175).update(sc.start)
    assert not st.feasible and not st.tentative
