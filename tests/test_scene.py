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
