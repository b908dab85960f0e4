"""Dungeon maps (marmotlab/Context_Aware_Navigation, Liang et al. 2023) as occupancy scenes.

640 x 480 RGB: grey 127 = obstacle, 195 = free, a yellow (255, 217, 0) block = start, a red
(238, 22, 31) block = target (anti-aliased edges tolerated). Start and goal are the
centroids of their marker pixels; marker pixels count as free. The image's bottom-left
corner is the world origin (0, 0); y grows upwards (image rows are flipped).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..errors import GrlsnamInputError
from ..robot import RingParams
from .scene import Occupancy, Scene, read_png

SHIPPED_MAPS = Path(__file__).resolve().parent.parent / "data" / "dungeon"  # test/1-3.png, train/1-2.png (MIT)


def _marker_centroid(mask: np.ndarray, name: str, path, resolution: float) -> np.ndarray:
    if mask.sum() < 4:
        raise GrlsnamInputError("dungeon", str(path), f"PNG has no {name} marker")
    iy, ix = np.nonzero(mask)
    return np.array([(ix.mean() + 0.5) * resolution, (iy.mean() + 0.5) * resolution])


def load_dungeon(path, resolution: float = 0.05, robot: RingParams | None = None, field: str = "occupancy.png") -> Scene:
    """Load a dungeon PNG as a :class:`Scene` with an occupancy raster at ``resolution`` m/px
    (an unreadable PNG is an error naming ``field``)."""
    if not (isinstance(resolution, (int, float)) and np.isfinite(resolution) and resolution > 0):
        raise GrlsnamInputError("resolution", resolution, "must be a finite number > 0")
    rgb = read_png(path, field).astype(np.int32)[::-1]  # row 0 = bottom
    r, g, b = rgb[..., 0], rgb[..., 1], rgb[..., 2]
    yellow = (r > 200) & (g > 170) & (b < 100)
    red = (r > 200) & (g < 120) & (b < 120)
    start = _marker_centroid(yellow, "start (yellow)", path, resolution)
    goal = _marker_centroid(red, "target (red)", path, resolution)
    grey = (np.abs(r - 127) < 20) & (np.abs(g - 127) < 20) & (np.abs(b - 127) < 20)
    grid = grey & ~yellow & ~red
    h, w = grid.shape
    occ = Occupancy(grid, float(resolution), np.zeros(2), png=str(path))
    name = f"dungeon-{Path(path).stem}"
    scene = Scene(name, np.array([0.0, 0.0, w * resolution, h * resolution]), start, goal,
                  np.zeros((0, 3)), occ, robot or RingParams(), meta={"source": str(path)})
    scene.check_start()
    return scene
