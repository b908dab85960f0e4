"""Every method behind one contract (:class:`Method`), registered in one place (:mod:`.registry`):
GRL-SNAM (:mod:`.navigator`), the A* references (:mod:`.astar`), the local reactive baselines and
their ``-point`` variants (:mod:`.local`) and the deep-RL policies (:mod:`.deep_rl`).

    from grlsnam.methods import get
    episode = get("cbf").run_one(scene, seed=0)
"""

from .base import EpisodeSettings, Method  # noqa: F401
from .registry import find, get, names, register  # noqa: F401


def run_method(name: str, scene, seed: int = 0, settings: EpisodeSettings = EpisodeSettings()) -> dict:
    """One episode of method ``name`` on ``scene``."""
    return get(name).run_one(scene, seed, settings)
