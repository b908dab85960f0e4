"""Scenes: world bounds, circular obstacles, an optional occupancy raster, start, goal, robot.

The JSON format ``grlsnam-scene/1`` is documented in ``docs/scene-format.md``. Signed
distance to the true world: analytic for circles; for a raster, an SDF built with
``scipy.ndimage.distance_transform_edt`` and sampled bilinearly by the Warp kernel
(:func:`grlsnam.physics.raster_sdf_at`). World bounds are walls for the planners and the
navigator (the grid covers exactly the bounds).
"""

from __future__ import annotations

import dataclasses
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from scipy import ndimage

from .. import jsonio
from ..errors import GrlsnamInputError, is_number
from ..robot import RingParams

FORMAT = "grlsnam-scene/1"
MAX_GRID_CELLS = 20_000_000  # rasters (world grids, maps): about 160 MB per float64 map
# every coordinate (bounds, obstacle centres and radii, the raster origin) within +-MAX_COORD m, and
# a raster cell at least MIN_RESOLUTION m wide: a world that overflows float64 arithmetic (bounds near
# 1e308) or a cell so small that world positions are 1e300 cells from the raster origin is refused
# with one line instead of failing deep in numpy or matplotlib
MAX_COORD = 1e9
MIN_RESOLUTION = 1e-6


def _number(value, fieldname: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise GrlsnamInputError(fieldname, value, "must be a number")
    if not is_number(value):   # NaN, infinities, and integers beyond float range
        raise GrlsnamInputError(fieldname, value, "must be finite")
    return float(value)


def _point(value, fieldname: str) -> np.ndarray:
    if not isinstance(value, (list, tuple)) or len(value) != 2:
        raise GrlsnamInputError(fieldname, value, "must be a list [x, y]")
    return np.array([_number(v, f"{fieldname}[{i}]") for i, v in enumerate(value)])


@dataclass
class Occupancy:
    """Boolean grid (True = obstacle); ``grid[iy, ix]`` covers the cell whose lower-left corner is
    ``origin + (ix, iy) * resolution`` (row 0 at the bottom)."""

    grid: np.ndarray
    resolution: float
    origin: np.ndarray
    png: str | None = None

    @property
    def shape(self):
        return self.grid.shape

    @property
    def extent(self):
        h, w = self.grid.shape
        x0, y0 = self.origin
        return (x0, y0, x0 + w * self.resolution, y0 + h * self.resolution)

    def cell_centres(self) -> tuple[np.ndarray, np.ndarray]:
        """World x and y of every cell centre, each (H, W) like ``grid``."""
        h, w = self.grid.shape
        xs = self.origin[0] + (np.arange(w) + 0.5) * self.resolution
        ys = self.origin[1] + (np.arange(h) + 0.5) * self.resolution
        return np.meshgrid(xs, ys)

    def sdf(self) -> np.ndarray:
        """Signed distance at cell centres (m): + in free space, - inside obstacles.

        Cell-centre EDT distances minus half a cell approximate the distance to the boundary.
        """
        return grid_sdf(self.grid, self.resolution)

    def occupied_at(self, points) -> np.ndarray:
        pts = np.atleast_2d(np.asarray(points, dtype=np.float64))
        ij = np.floor((pts - self.origin) / self.resolution).astype(int)
        h, w = self.grid.shape
        inside = (ij[:, 0] >= 0) & (ij[:, 0] < w) & (ij[:, 1] >= 0) & (ij[:, 1] < h)
        out = np.zeros(len(pts), dtype=bool)
        out[inside] = self.grid[ij[inside, 1], ij[inside, 0]]
        return out


def grid_sdf(grid: np.ndarray, resolution: float) -> np.ndarray:
    """Signed distance field of a boolean obstacle grid at cell centres (metres)."""
    grid = np.asarray(grid, dtype=bool)
    if not grid.any():
        return np.full(grid.shape, 1e3)
    outside = ndimage.distance_transform_edt(~grid) * resolution
    inside = ndimage.distance_transform_edt(grid) * resolution
    half = 0.5 * resolution
    return np.where(grid, -(inside - half), outside - half)


@dataclass
class Scene:
    name: str
    bounds: np.ndarray
    start: np.ndarray
    goal: np.ndarray
    obstacles: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    occupancy: Occupancy | None = None
    robot: RingParams = field(default_factory=RingParams)
    meta: dict = field(default_factory=dict)
    start_scale: float = 1.0   # the ring's scale s at the start, in [s_min, 1] (< 1 where it starts squeezed)

    def __post_init__(self):
        self.bounds = np.asarray(self.bounds, dtype=np.float64)
        self.start = np.asarray(self.start, dtype=np.float64)
        self.goal = np.asarray(self.goal, dtype=np.float64)
        self.obstacles = np.asarray(self.obstacles, dtype=np.float64).reshape(-1, 3)
        validate_scene(self)

    # ---------------------------------------------------------------- geometry
    @property
    def size(self):
        return self.bounds[2] - self.bounds[0], self.bounds[3] - self.bounds[1]

    def raster_sdf(self) -> np.ndarray | None:
        if self.occupancy is None:
            return None
        if "_sdf" not in self.meta:
            self.meta["_sdf"] = self.occupancy.sdf()
        return self.meta["_sdf"]

    def signed_distance(self, points) -> tuple[np.ndarray, np.ndarray]:
        """Signed distance (M,) from points (M, 2) to the nearest true obstacle and its gradient (M, 2)."""
        pts = np.atleast_2d(np.asarray(points, dtype=np.float64))
        best = np.full(len(pts), np.inf)
        grad = np.zeros_like(pts)
        if len(self.obstacles):
            diff = pts[:, None, :] - self.obstacles[None, :, :2]
            dist = np.linalg.norm(diff, axis=-1)
            d = dist - self.obstacles[None, :, 2]
            k = np.argmin(d, axis=1)
            rows = np.arange(len(pts))
            best = d[rows, k]
            grad = diff[rows, k] / np.maximum(dist[rows, k], 1e-12)[:, None]
        if self.occupancy is not None:
            from ..physics import raster_sdf_at

            occ = self.occupancy
            dr, gr = raster_sdf_at(self.raster_sdf(), occ.origin, occ.resolution, pts)
            use = dr < best
            best = np.where(use, dr, best)
            grad = np.where(use[:, None], gr, grad)
        return best, grad

    def clearance(self, points) -> np.ndarray:
        """Distance (M,) from points (M, 2) to the nearest true obstacle or bound (negative inside)."""
        pts = np.atleast_2d(np.asarray(points, dtype=np.float64))
        d = self.signed_distance(pts)[0]
        wall = np.minimum((pts - self.bounds[:2]).min(axis=1), (self.bounds[2:] - pts).min(axis=1))
        return np.minimum(d, wall)

    @property
    def start_radius(self) -> float:
        """The ring's radius at the start: ``start_scale`` times the rest radius."""
        return self.start_scale * self.robot.rest_radius

    def check_start(self) -> None:
        """Refuse a start whose ring (a disc of its start radius) overlaps an obstacle or the bounds:
        such an episode would be a collision at its first step, not a navigation task."""
        c = float(self.clearance(self.start)[0]) - self.start_radius
        if c <= 0.0:
            raise GrlsnamInputError("start", [float(v) for v in self.start],
                                    f"the ring (start radius {self.start_radius:.3f} m) overlaps an obstacle or "
                                    f"the bounds by {-c:.3f} m: move the start or give a smaller start_scale")

    def grid_shape(self, resolution: float = 0.05) -> tuple[int, int]:
        """(width, height) in cells of the world raster at ``resolution``; refuses (before any
        allocation) a raster of more than MAX_GRID_CELLS cells, naming the size and the limit."""
        if not (np.isfinite(resolution) and resolution > 0):
            raise GrlsnamInputError("resolution", resolution, "must be a finite number > 0")
        wf = (self.bounds[2] - self.bounds[0]) / resolution
        hf = (self.bounds[3] - self.bounds[1]) / resolution
        if wf * hf > MAX_GRID_CELLS:
            raise GrlsnamInputError("bounds", [float(v) for v in self.bounds],
                                    f"a {wf:.3g} x {hf:.3g} raster at {resolution} m/cell has {wf * hf:.3g} cells "
                                    f"(limit {MAX_GRID_CELLS:.0e}): use smaller bounds or a coarser resolution")
        return max(1, int(round(wf))), max(1, int(round(hf)))

    def occupancy_grid(self, resolution: float = 0.05) -> Occupancy:
        """The true world rasterised over the bounds: a cell is blocked if its centre is inside an
        obstacle (circles exactly; the raster by nearest cell)."""
        w, h = self.grid_shape(resolution)
        occ = Occupancy(np.zeros((h, w), dtype=bool), resolution, self.bounds[:2].copy())
        gx, gy = occ.cell_centres()
        for cx, cy, r in self.obstacles:
            occ.grid |= (gx - cx) ** 2 + (gy - cy) ** 2 <= r * r
        if self.occupancy is not None:
            occ.grid |= self.occupancy.occupied_at(np.stack([gx.ravel(), gy.ravel()], 1)).reshape(h, w)
        return occ

    def circles_for_physics(self) -> np.ndarray:
        return self.obstacles.copy()

    # ---------------------------------------------------------------- JSON
    def to_dict(self, png_path: str | None = None) -> dict:
        d = {
            "format": FORMAT,
            "name": self.name,
            "bounds": [float(v) for v in self.bounds],
            "start": [float(v) for v in self.start],
            "goal": [float(v) for v in self.goal],
            "obstacles": [{"center": [float(x), float(y)], "radius": float(r)} for x, y, r in self.obstacles],
            "robot": {"rest_radius": float(self.robot.rest_radius)},
        }
        if self.start_scale != 1.0:
            d["start_scale"] = float(self.start_scale)
        if self.occupancy is not None:
            png = png_path or self.occupancy.png
            if png is None:
                raise GrlsnamInputError("occupancy.png", None, "a scene with a raster needs a PNG path to be saved")
            d["occupancy"] = {"png": png, "resolution": float(self.occupancy.resolution),
                              "origin": [float(v) for v in self.occupancy.origin]}
        return d

    @classmethod
    def load(cls, path) -> "Scene":
        """Read a scene file written by :meth:`save` (or by hand: docs/scene-format.md); the same as
        :func:`load_scene`. Bad content is refused with one line naming the field."""
        return load_scene(path)

    def save(self, path) -> Path:
        """Write the scene (and its raster as ``<stem>.png`` beside it, if any) atomically."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        png_rel = None
        if self.occupancy is not None:
            png_rel = path.with_suffix(".png").name
            save_occupancy_png(self.occupancy.grid, path.with_suffix(".png"))
        return jsonio.write(path, self.to_dict(png_rel), indent=1)


def validate_scene(scene: Scene) -> None:
    b = scene.bounds
    if b.shape != (4,) or not np.all(np.isfinite(b)):
        raise GrlsnamInputError("bounds", b.tolist(), "must be 4 finite numbers [xmin, ymin, xmax, ymax]")
    if np.any(np.abs(b) > MAX_COORD):
        raise GrlsnamInputError("bounds", b.tolist(), f"every coordinate must be within +-{MAX_COORD:.0e} m")
    if not (b[0] < b[2] and b[1] < b[3]):
        raise GrlsnamInputError("bounds", b.tolist(), "need xmin < xmax and ymin < ymax")
    for i, (x, y, r) in enumerate(scene.obstacles):
        if not np.all(np.isfinite([x, y, r])):
            raise GrlsnamInputError(f"obstacles[{i}]", [x, y, r], "must be finite")
        if r <= 0:
            raise GrlsnamInputError(f"obstacles[{i}].radius", float(r), "must be > 0")
        if max(abs(x), abs(y), r) > MAX_COORD:
            raise GrlsnamInputError(f"obstacles[{i}]", [float(x), float(y), float(r)],
                                    f"centre and radius must be within +-{MAX_COORD:.0e} m")
    if scene.occupancy is not None:
        _check_raster_geometry(scene.occupancy.resolution, scene.occupancy.origin)
    s0, rob = scene.start_scale, scene.robot
    if not (np.isfinite(s0) and rob.s_min <= s0 <= 1.0):
        raise GrlsnamInputError("start_scale", float(s0), f"must be in [s_min, 1] = [{rob.s_min}, 1]")
    for name in ("start", "goal"):
        p = getattr(scene, name)
        if p.shape != (2,) or not np.all(np.isfinite(p)):
            raise GrlsnamInputError(name, p.tolist(), "must be 2 finite numbers")
        if not (b[0] <= p[0] <= b[2] and b[1] <= p[1] <= b[3]):
            raise GrlsnamInputError(name, p.tolist(), f"is outside the bounds {b.tolist()}")
        if len(scene.obstacles):
            d = np.linalg.norm(scene.obstacles[:, :2] - p, axis=1) - scene.obstacles[:, 2]
            if np.any(d < 0):
                k = int(np.argmin(d))
                raise GrlsnamInputError(name, p.tolist(), f"is inside obstacle {k}")
        if scene.occupancy is not None and scene.occupancy.occupied_at(p)[0]:
            raise GrlsnamInputError(name, p.tolist(), "is inside an occupied raster cell")


def _check_raster_geometry(resolution, origin) -> None:
    """The occupancy raster's cell size and origin (MIN_RESOLUTION, MAX_COORD)."""
    if not (is_number(resolution) and resolution >= MIN_RESOLUTION):
        raise GrlsnamInputError("occupancy.resolution", resolution,
                                f"must be a finite number >= {MIN_RESOLUTION:.0e} m per pixel")
    o = np.asarray(origin, dtype=np.float64)
    if o.shape != (2,) or not np.all(np.isfinite(o)) or np.any(np.abs(o) > MAX_COORD):
        raise GrlsnamInputError("occupancy.origin", o.tolist(), f"must be 2 numbers within +-{MAX_COORD:.0e} m")


# ----------------------------------------------------------------------------- PNG rasters
def read_png(path, field: str = "occupancy.png") -> np.ndarray:
    """An image as an (H, W, 3) uint8 array; refuses, from the header alone, an image of more than
    MAX_GRID_CELLS pixels. Errors name ``field``."""
    import warnings

    from PIL import Image, UnidentifiedImageError

    too_big = f"is over the limit of {MAX_GRID_CELLS / 1e6:.0f} Mpx"
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", Image.DecompressionBombWarning)  # refused below, by our own limit
            im = Image.open(path)
        with im:
            w, h = im.size
            if w * h > MAX_GRID_CELLS:
                raise GrlsnamInputError(field, str(path), f"{w} x {h} = {w * h / 1e6:.0f} Mpx {too_big}")
            return np.asarray(im.convert("RGB"))
    except Image.DecompressionBombError:
        raise GrlsnamInputError(field, str(path), f"the image {too_big}") from None
    except (OSError, UnidentifiedImageError) as exc:
        raise GrlsnamInputError(field, str(path), f"cannot read PNG ({exc.__class__.__name__})") from None


def load_occupancy_png(path, resolution: float, origin) -> Occupancy:
    """A PNG as occupancy: luminance < 128 is an obstacle; the image's top row is the largest y."""
    rgb = read_png(path).astype(np.float64)
    lum = 0.299 * rgb[..., 0] + 0.587 * rgb[..., 1] + 0.114 * rgb[..., 2]
    grid = (lum < 128)[::-1].copy()
    return Occupancy(grid, float(resolution), np.asarray(origin, dtype=np.float64), png=str(path))


def save_occupancy_png(grid: np.ndarray, path) -> None:
    from PIL import Image

    img = np.where(np.asarray(grid, dtype=bool)[::-1], 0, 255).astype(np.uint8)
    tmp = Path(str(path) + ".tmp")
    Image.fromarray(img, mode="L").save(tmp, format="PNG")
    os.replace(tmp, path)


# ----------------------------------------------------------------------------- parse
_TOP_FIELDS = {"format", "name", "bounds", "start", "goal", "obstacles", "occupancy", "robot", "start_scale"}
_ROBOT_FIELDS = {f.name for f in dataclasses.fields(RingParams)}


def scene_from_dict(data, base_dir: Path | None = None) -> Scene:
    if not isinstance(data, dict):
        raise GrlsnamInputError("scene", type(data).__name__, "must be a JSON object")
    if "format" not in data:
        raise GrlsnamInputError("format", None, f"missing; expected {FORMAT!r}")
    if data["format"] != FORMAT:
        raise GrlsnamInputError("format", data["format"], f"unknown scene format version; expected {FORMAT!r}")
    unknown = sorted(set(data) - _TOP_FIELDS)
    if unknown:
        raise GrlsnamInputError(unknown[0], data[unknown[0]], "unknown field")
    for req in ("name", "bounds", "start", "goal", "obstacles"):
        if req not in data:
            raise GrlsnamInputError(req, None, "missing required field")
    if not isinstance(data["name"], str):
        raise GrlsnamInputError("name", data["name"], "must be a string")
    bounds = data["bounds"]
    if not isinstance(bounds, (list, tuple)) or len(bounds) != 4:
        raise GrlsnamInputError("bounds", bounds, "must be a list [xmin, ymin, xmax, ymax]")
    bounds = [_number(v, f"bounds[{i}]") for i, v in enumerate(bounds)]
    start = _point(data["start"], "start")
    goal = _point(data["goal"], "goal")
    obs = data["obstacles"]
    if not isinstance(obs, list):
        raise GrlsnamInputError("obstacles", obs, "must be a list")
    circles = []
    for i, o in enumerate(obs):
        if not isinstance(o, dict):
            raise GrlsnamInputError(f"obstacles[{i}]", o, "must be an object {center, radius}")
        for key in ("center", "radius"):
            if key not in o:
                raise GrlsnamInputError(f"obstacles[{i}].{key}", None, "missing")
        extra = sorted(set(o) - {"center", "radius"})
        if extra:
            raise GrlsnamInputError(f"obstacles[{i}].{extra[0]}", o[extra[0]], "unknown field")
        c = _point(o["center"], f"obstacles[{i}].center")
        r = _number(o["radius"], f"obstacles[{i}].radius")
        if r <= 0:
            raise GrlsnamInputError(f"obstacles[{i}].radius", r, "must be > 0")
        circles.append([c[0], c[1], r])
    occupancy = None
    if data.get("occupancy") is not None:
        occ = data["occupancy"]
        if not isinstance(occ, dict):
            raise GrlsnamInputError("occupancy", occ, "must be an object {png, resolution, origin}")
        for key in ("png", "resolution", "origin"):
            if key not in occ:
                raise GrlsnamInputError(f"occupancy.{key}", None, "missing")
        if not isinstance(occ["png"], str):
            raise GrlsnamInputError("occupancy.png", occ["png"], "must be a path string")
        res = _number(occ["resolution"], "occupancy.resolution")
        if res <= 0:
            raise GrlsnamInputError("occupancy.resolution", res, "must be > 0")
        origin = _point(occ["origin"], "occupancy.origin")
        _check_raster_geometry(res, origin)   # before the image is read
        png = Path(occ["png"])
        if not png.is_absolute() and base_dir is not None:
            png = base_dir / png
        occupancy = load_occupancy_png(png, res, origin)
        occupancy.png = occ["png"]
    robot = RingParams()
    if data.get("robot") is not None:
        rob = data["robot"]
        if not isinstance(rob, dict):
            raise GrlsnamInputError("robot", rob, "must be an object")
        for key, value in rob.items():
            if key not in _ROBOT_FIELDS:
                raise GrlsnamInputError(f"robot.{key}", value, "unknown robot parameter")
        robot = RingParams(**rob)  # checks each value: type, integer, finite, its documented range
    start_scale = _number(data.get("start_scale", 1.0), "start_scale")
    scene = Scene(data["name"], np.array(bounds), start, goal, np.array(circles).reshape(-1, 3), occupancy, robot,
                  start_scale=start_scale)
    scene.check_start()
    return scene


def load_scene(path) -> Scene:
    """A scene file (``grlsnam-scene/1``, docs/scene-format.md); a raster's relative PNG path is
    relative to the file. The same as :meth:`Scene.load`."""
    from ..jsonio import read

    path = Path(path)
    return scene_from_dict(read(path, "scene"), path.parent)
