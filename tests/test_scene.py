"""Scenes: JSON format, validation errors naming the field, signed distances, dungeon maps."""

import json
from pathlib import Path

import numpy as np
import pytest

from grlsnam.world.dungeon import load_dungeon
from grlsnam.errors import GrlsnamInputError
from grlsnam.world.grid_path import feasible_path
from grlsnam.world.scene import Scene, load_scene, scene_from_dict

from .conftest import DATA

BASE = {"format": "grlsnam-scene/1", "name": "doorway", "bounds": [0, 0, 4, 2], "start": [0.5, 1.0],
        "goal": [3.5, 1.0], "obstacles": [{"center": [2.0, 0.2], "radius": 0.3}], "robot": {"rest_radius": 0.35}}


def _with(**kw):
    d = json.loads(json.dumps(BASE))
    d.update(kw)
    return d


def test_roundtrip(tmp_path):
    scene = scene_from_dict(BASE)
    path = scene.save(tmp_path / "s.json")
    again = load_scene(path)
    assert again.name == "doorway"
    assert np.array_equal(again.obstacles, scene.obstacles)
    assert again.robot.rest_radius == 0.35
    assert json.loads(path.read_text())["format"] == "grlsnam-scene/1"


@pytest.mark.parametrize("data, field", [
    ({k: v for k, v in BASE.items() if k != "goal"}, "goal"),
    (_with(format="grlsnam-scene/9"), "format"),
    (_with(bounds=[0, 0, "4", 2]), "bounds[2]"),
    (_with(start=[float("nan"), 1.0]), "start[0]"),
    (_with(start=[10**400, 1.0]), "start[0]"),   # a JSON integer beyond float range (was an OverflowError)
    (_with(obstacles=[{"center": [2.0, 0.2], "radius": 10**400}]), "obstacles[0].radius"),
    (_with(robot={"n_ctrl": 10**400}), "robot.n_ctrl"),
    (_with(obstacles=[{"center": [2.0, 0.2], "radius": 0.0}]), "obstacles[0].radius"),
    (_with(obstacles=[{"center": [2.0, 0.2]}]), "obstacles[0].radius"),
    (_with(start=[2.0, 0.3]), "start"),
    (_with(goal=[5.0, 1.0]), "goal"),
    (_with(bounds=[0, 0, -1, 2]), "bounds"),
    (_with(robot={"rest_radius": -0.1}), "robot.rest_radius"),
    (_with(robot={"wheels": 4}), "robot.wheels"),
    (_with(robot={"dt": 0.5}), "robot.dt"),
    (_with(robot={"n_ctrl": 2_000_000}), "robot.n_ctrl"),
    (_with(robot={"k_bulk": -1.0}), "robot.k_bulk"),
    (_with(robot={"gamma_center": -0.5}), "robot.gamma_center"),
    (_with(robot={"contact_mu": -0.1}), "robot.contact_mu"),
    (_with(robot={"s_min": 0.001}), "robot.s_min"),
    (_with(robot={"s_max": 50}), "robot.s_max"),
    (_with(robot={"n_samples": 10}), "robot.n_samples"),
    # the ring at rest (radius 0.35) overlaps the left bound / the obstacle at the start
    (_with(start=[0.2, 1.0]), "start"),
    (_with(start=[2.0, 0.8]), "start"),
    (_with(occupancy={"png": "missing.png", "resolution": 0.05, "origin": [0, 0]}), "occupancy.png"),
    (_with(occupancy={"png": "a.png", "resolution": -1, "origin": [0, 0]}), "occupancy.resolution"),
])
def test_bad_input_names_the_field(data, field):
    with pytest.raises(GrlsnamInputError) as err:
        scene_from_dict(data)
    assert err.value.field == field
    assert field in str(err.value)


def test_unreadable_file_and_json(tmp_path):
    with pytest.raises(GrlsnamInputError, match="scene"):
        load_scene(tmp_path / "nope.json")
    bad = tmp_path / "bad.json"
    bad.write_text("{ not json")
    with pytest.raises(GrlsnamInputError, match="invalid JSON"):
        load_scene(bad)
    png = tmp_path / "broken.png"
    png.write_bytes(b"not a png")
    d = _with(occupancy={"png": "broken.png", "resolution": 0.05, "origin": [0, 0]})
    (tmp_path / "s.json").write_text(json.dumps(d))
    with pytest.raises(GrlsnamInputError, match="occupancy.png"):
        load_scene(tmp_path / "s.json")


def test_circle_signed_distance_known_answers():
    scene = scene_from_dict(BASE)
    d, g = scene.signed_distance([[2.0, 1.0], [2.0, 0.2], [2.5, 0.2]])
    assert np.allclose(d, [0.8 - 0.3, -0.3, 0.2])
    assert np.allclose(g[0], [0, 1]) and np.allclose(g[2], [1, 0])


def test_raster_sdf_approximates_true_distance(tmp_path):
    circle = scene_from_dict(BASE)
    occ = circle.occupancy_grid(0.02)
    occ.png = "occ.png"
    raster = Scene("r", circle.bounds, circle.start, circle.goal, np.zeros((0, 3)), occ)
    path = raster.save(tmp_path / "r.json")
    loaded = load_scene(path)
    assert loaded.occupancy is not None and loaded.occupancy.grid.sum() == occ.grid.sum()
    pts = np.array([[2.0, 1.0], [2.6, 0.2], [1.2, 0.8], [2.0, 0.25]])
    d_true, _ = circle.signed_distance(pts)
    d_r, g_r = loaded.signed_distance(pts)
    assert np.allclose(d_r, d_true, atol=0.03)
    assert np.allclose(np.linalg.norm(g_r[:3], axis=1), 1.0, atol=0.1)


def test_dungeon_map_loads_with_markers():
    scene = load_dungeon(DATA / "dungeon" / "1.png", resolution=0.05)
    assert scene.bounds.tolist() == [0.0, 0.0, 32.0, 24.0]
    assert scene.occupancy.grid.shape == (480, 640)
    assert not scene.occupancy.occupied_at(scene.start)[0] and not scene.occupancy.occupied_at(scene.goal)[0]
    assert 0.5 < scene.occupancy.grid.mean() < 0.9
    assert feasible_path(scene, scene.robot.r_min, 0.1) is not None


def test_dungeon_resolution_scales_world():
    a = load_dungeon(DATA / "dungeon" / "2.png", resolution=0.05)
    b = load_dungeon(DATA / "dungeon" / "2.png", resolution=0.1)
    assert np.allclose(2 * a.start, b.start) and np.allclose(2 * a.bounds, b.bounds)


def test_dungeon_without_markers_is_rejected(tmp_path):
    from PIL import Image

    img = np.full((40, 60, 3), 195, dtype=np.uint8)
    img[:, :5] = 127
    Image.fromarray(img).save(tmp_path / "plain.png")
    with pytest.raises(GrlsnamInputError, match="marker"):
        load_dungeon(tmp_path / "plain.png")
    with pytest.raises(GrlsnamInputError, match="resolution"):
        load_dungeon(DATA / "dungeon" / "1.png", resolution=0.0)


def test_valid_robot_ranges_are_the_documented_ones():
    """docs/physics.md's range table is the one the code enforces (no stale documentation), and
    each bound is where acceptance flips."""
    import dataclasses
    import re

    from grlsnam.physics import RING_PARAM_RANGES, RingParams

    doc = (Path(__file__).resolve().parent.parent / "docs" / "physics.md").read_text()
    rows = dict(re.findall(r"^\| `(\w+)` \| ([\[(][^|]+\]) \|$", doc, flags=re.M))
    want = {k: f"{'(' if op else '['}{lo:g}, {hi:g}]" for k, (lo, hi, op) in RING_PARAM_RANGES.items()}
    assert rows == want
    assert set(RING_PARAM_RANGES) == {f.name for f in dataclasses.fields(RingParams)}
    RingParams(dt=0.1, contact_mu=1.0, k_bulk=0.0)  # the closed ends are valid
    for kw in ({"dt": 0.0}, {"dt": 0.1000001}, {"contact_mu": 1.01}, {"n_ctrl": 257}):
        with pytest.raises(GrlsnamInputError):
            RingParams(**kw)


def test_generated_starts_clear_the_ring():
    """Every family scene starts with the ring at rest clear of obstacles and bounds: the
    test-ood sine corridors 2 and 5 used to start 2 cm inside a wall (baselines collided at step 1)."""
    from grlsnam.world.families import family_scenes
    from grlsnam.world.generators import START_MARGIN

    for scene in family_scenes("test-ood", 4, start=2):
        assert scene.clearance(scene.start)[0] - scene.robot.rest_radius >= START_MARGIN


def test_oversized_world_and_image_refused_before_allocation(tmp_path):
    from PIL import Image

    from grlsnam.world.scene import MAX_GRID_CELLS, read_png

    wide = scene_from_dict(_with(bounds=[0, 0, 1e5, 1e5], goal=[3.5, 1.0]))
    with pytest.raises(GrlsnamInputError, match="cells") as err:
        wide.occupancy_grid(0.05)
    assert err.value.field == "bounds"
    side = int(np.sqrt(MAX_GRID_CELLS)) + 10
    Image.new("L", (side, side), 255).save(tmp_path / "big.png")
    with pytest.raises(GrlsnamInputError, match="Mpx") as err:
        read_png(tmp_path / "big.png")
    assert err.value.field == "occupancy.png"


def test_an_atomic_write_that_fails_leaves_no_temporary_file(tmp_path):
    """jsonio.write and Scene.save write a .tmp and rename it; when the rename fails (the target
    is a folder), the .tmp goes too."""
    from grlsnam import jsonio
    from grlsnam.world.generators import generate

    target = tmp_path / "taken"
    target.mkdir()
    (target / "inside").write_text("x")
    with pytest.raises(OSError):
        jsonio.write(target, {"a": 1})
    with pytest.raises(OSError):
        generate("gates", 1).save(target)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["taken"]


def test_scene_load_is_load_scene_and_inverts_save(tmp_path):
    """Scene.load (documented beside Scene.save) reads what save wrote, a raster included."""
    from grlsnam.world.scene import Occupancy

    grid = np.zeros((10, 12), dtype=bool)
    grid[6:9, 8:11] = True
    scene = Scene("rastered", [0, 0, 4, 2], [0.5, 1.0], [3.5, 0.5], [[2.0, 0.2, 0.3]],
                  Occupancy(grid, 0.1, np.array([1.5, 1.0])))
    path = scene.save(tmp_path / "sub" / "r.json")
    again = Scene.load(path)
    assert isinstance(again, Scene) and again.name == "rastered"
    assert np.array_equal(again.occupancy.grid, grid) and again.occupancy.resolution == 0.1
    assert np.array_equal(again.occupancy.origin, [1.5, 1.0]) and np.array_equal(again.obstacles, scene.obstacles)
    assert load_scene(path).to_dict() == again.to_dict()
    doc = (Path(__file__).resolve().parent.parent / "docs" / "scene-format.md").read_text()
    assert "Scene.load(" in doc and "load_scene(" in doc


def _show(path, tmp_path, *extra):
    import subprocess
    import sys

    return subprocess.run([sys.executable, "-m", "grlsnam", "scene", "show", str(path), "--out",
                           str(tmp_path / "x.png"), *extra], capture_output=True, text=True)


@pytest.mark.parametrize("case, field", [
    ("huge-bounds", "bounds"),
    ("tiny-resolution", "occupancy.resolution"),
])
def test_malformed_scenes_end_in_one_line_naming_the_field(tmp_path, case, field):
    """Bounds near 1e308 (their width overflows) and a vanishingly small raster cell used to end in
    a matplotlib traceback, numpy warnings and a misleading start error; now one line, exit 2."""
    from PIL import Image

    Image.fromarray(np.full((8, 8), 255, np.uint8), "L").save(tmp_path / "m.png")
    if case == "huge-bounds":
        data = _with(bounds=[-1e308, -1e308, 1e308, 1e308])
    else:
        data = _with(occupancy={"png": "m.png", "resolution": 1e-300, "origin": [1.0, 1.0]})
    path = tmp_path / "s.json"
    path.write_text(json.dumps(data))
    with pytest.raises(GrlsnamInputError) as err:
        scene = load_scene(path)
        scene.grid_shape(0.05)
        feasible_path(scene, scene.robot.r_min, 0.05)
    assert err.value.field == field and "\n" not in str(err.value)
    for extra in ((), ("--path",)):
        r = _show(path, tmp_path, *extra)
        assert r.returncode == 2, r.stderr
        lines = r.stderr.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith(f"grlsnam: error: {field}:"), r.stderr
        assert not (tmp_path / "x.png").exists()


def test_scene_geometry_limits_are_edges_not_gaps():
    """The limits refuse only past their values: bounds at +-1e9 m and a 1e-6 m cell are scenes."""
    from grlsnam.world.scene import MAX_COORD, MIN_RESOLUTION, Occupancy

    ok = Scene("edge", [-MAX_COORD, -MAX_COORD, MAX_COORD, MAX_COORD], [0.5, 1.0], [3.5, 1.0])
    assert ok.size == (2 * MAX_COORD, 2 * MAX_COORD)
    grid = np.zeros((4, 4), dtype=bool)
    Scene("fine", [0, 0, 4, 2], [0.5, 1.0], [3.5, 1.0], occupancy=Occupancy(grid, MIN_RESOLUTION, np.array([3.0, 1.5])))
    with pytest.raises(GrlsnamInputError, match="occupancy.resolution"):
        Scene("finer", [0, 0, 4, 2], [0.5, 1.0], [3.5, 1.0],
              occupancy=Occupancy(grid, MIN_RESOLUTION / 2, np.array([3.0, 1.5])))
    with pytest.raises(GrlsnamInputError, match="obstacles\\[0\\]"):
        Scene("far", [0, 0, 4, 2], [0.5, 1.0], [3.5, 1.0], [[2 * MAX_COORD, 0.0, 1.0]])


def test_start_scale_round_trips_and_is_checked(tmp_path):
    """A squeezed start: the ring at s = start_scale must clear the start, 1 is the default (not
    written), and a scale outside [s_min, 1] is refused naming the field."""
    circles = np.array([[1.0, 1.0 + 0.35 + 0.25, 0.35]])   # 0.25 m from the start: the ring at rest overlaps
    with pytest.raises(GrlsnamInputError, match="start"):
        Scene("s", [0, 0, 4, 3], [1.0, 1.0], [3.5, 1.0], circles).check_start()
    s = Scene("s", [0, 0, 4, 3], [1.0, 1.0], [3.5, 1.0], circles, start_scale=0.5)
    s.check_start()   # a 0.175 m ring fits
    path = s.save(tmp_path / "s.json")
    assert load_scene(path).start_scale == 0.5
    assert "start_scale" not in Scene("t", [0, 0, 4, 3], [1.0, 1.0], [3.5, 1.0]).to_dict()
    with pytest.raises(GrlsnamInputError, match="start_scale"):
        Scene("s", [0, 0, 4, 3], [1.0, 1.0], [3.5, 1.0], circles, start_scale=0.3)
