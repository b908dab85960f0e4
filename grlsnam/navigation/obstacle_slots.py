"""Each robot's physics obstacle set and the alpha table (Algorithm 3 lines 7, 15 and 28-30).

The physics has ``n_slots`` obstacle slots per robot: the known circles within reach of the ring
(``ids`` into the belief map's rows, -1 for an empty slot, and their circles). alpha_i is kept per
known circle, not per slot, so an obstacle keeps its adapted weight when it leaves the physics and
comes back: ``alpha`` (B, M) is indexed by the belief map's row (NaN until the meta-policy proposed
it; the table grows with the map). Robots whose slots hold an obstacle without alpha are
``pending`` until the navigator asks the meta-policy.

The three tables live in Warp arrays (the navigator's adaptation kernel reads the slots and
updates alpha) with numpy mirrors (:class:`~grlsnam.physics.state.HostMirror`): ``ids``,
``circles`` and ``alpha`` are the host copies; ``table_version`` counts reallocations of the
alpha table (a launch prepared on the old array must be prepared again).
"""

from __future__ import annotations

import numpy as np
import warp as wp

from ..coefficients import E2_DEFAULTS
from ..physics.state import HostMirror


class ObstacleSlots:
    def __init__(self, batch: int, n_slots: int, n_alpha: int = 64):
        self._alpha = HostMirror.of(np.full((batch, n_alpha), np.nan), wp.float64)
        self._ids = HostMirror.of(np.full((batch, n_slots), -1, dtype=np.int64), wp.int64)
        self._circles = HostMirror.of(np.zeros((batch, n_slots, 3)), wp.float64)
        self.pending: set[int] = set()
        self.table_version = 0

    @property
    def alpha(self) -> np.ndarray:
        return self._alpha.host

    @property
    def ids(self) -> np.ndarray:
        return self._ids.host

    @property
    def circles(self) -> np.ndarray:
        return self._circles.host

    @property
    def arrays(self) -> tuple:
        """(ids, circles, alpha) as Warp arrays, for the kernels."""
        return self._ids.dev, self._circles.dev, self._alpha.dev

    def pull(self):
        for m in (self._alpha, self._ids, self._circles):
            m.pull()

    def push(self):
        for m in (self._alpha, self._ids, self._circles):
            m.push()

    def fill(self, b: int, ids: np.ndarray, circles: np.ndarray, n_known: int):
        """Robot b's slots hold the known circles ``ids`` (``circles`` their rows of the map, which
        has ``n_known`` rows now)."""
        self.ids[b] = -1
        self.ids[b, : len(ids)] = ids
        self.circles[b] = 0.0
        self.circles[b, : len(ids)] = circles
        if n_known > self.alpha.shape[1]:
            grow = max(self.alpha.shape[1], n_known - self.alpha.shape[1])
            table = np.concatenate([self.alpha, np.full((self.alpha.shape[0], grow), np.nan)], axis=1)
            self._alpha = HostMirror.of(table, wp.float64)
            self.table_version += 1
        if np.isnan(self.alpha[b, ids]).any():
            self.pending.add(b)

    def filled(self, b: int) -> np.ndarray:
        """Robot b's slot ids (the filled slots, in slot order: ``fill`` writes a prefix)."""
        return self.ids[b][self.ids[b] >= 0]

    def slot_list(self, b: int) -> list:
        """Obstacle ids in robot b's physics slots."""
        return self.filled(b).tolist()

    def filled_circles(self, b: int) -> np.ndarray:
        """The circles of robot b's filled slots (what the meta-policy's tokens are built from)."""
        return self.circles[b, : len(self.filled(b))]

    def alpha_of(self, b: int, ids) -> np.ndarray:
        """Current alpha of robot b's obstacles ``ids``."""
        return self.alpha[b, np.asarray(ids, dtype=np.int64)]

    def alpha_at(self, ids: np.ndarray, fill: float) -> np.ndarray:
        """alpha of each robot's obstacle ids (B, M), ``fill`` where the id is -1."""
        return np.where(ids >= 0, np.take_along_axis(self.alpha, np.maximum(ids, 0), axis=1), fill)

    def slot_alpha(self) -> np.ndarray:
        """(B, n_slots) alpha for the physics (an empty slot gets the E.2 value; it has no circle)."""
        return self.alpha_at(self.ids, E2_DEFAULTS["alpha"])
