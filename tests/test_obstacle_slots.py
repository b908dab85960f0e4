"""The physics slots and the alpha table (grlsnam.navigation.obstacle_slots)."""

import numpy as np

from grlsnam.coefficients import E2_DEFAULTS
from grlsnam.navigation.obstacle_slots import ObstacleSlots


def test_alpha_is_kept_per_obstacle_across_slot_changes_and_table_growth():
    s = ObstacleSlots(batch=2, n_slots=4, n_alpha=2)
    circles = np.arange(9.0).reshape(3, 3)
    s.fill(0, np.array([1, 0]), circles[[1, 0]], n_known=2)
    assert s.ids[0].tolist() == [1, 0, -1, -1] and np.array_equal(s.circles[0, :2], circles[[1, 0]])
    assert s.pending == {0} and s.slot_list(0) == [1, 0] and s.slot_list(1) == []
    assert np.array_equal(s.filled_circles(0), circles[[1, 0]]) and s.filled_circles(1).shape == (0, 3)
    s.alpha[0, [1, 0]] = [3.0, 4.0]
    s.pending.clear()
    # the map grew to 5 rows: the table grows, old weights stay, the new obstacle is pending
    s.fill(0, np.array([4, 1]), np.zeros((2, 3)), n_known=5)
    assert s.alpha.shape[1] >= 5 and s.alpha_of(0, [1, 0]).tolist() == [3.0, 4.0]
    assert s.pending == {0} and np.isnan(s.alpha[0, 4]) and not np.any(s.circles[0, 2:])
    s.alpha[0, 4] = 7.0
    assert s.slot_alpha()[0].tolist() == [7.0, 3.0, E2_DEFAULTS["alpha"], E2_DEFAULTS["alpha"]]
    assert s.alpha_at(np.array([[0, -1], [-1, -1]]), 0.0).tolist() == [[4.0, 0.0], [0.0, 0.0]]
    s.pending.clear()
    s.fill(1, np.array([], dtype=np.int64), np.zeros((0, 3)), n_known=5)
    assert s.pending == set(), "no obstacle, nothing to propose"
