"""Procedural generators: deterministic, solvable at minimum scale, never trivial; families."""

import numpy as np
import pytest

from grlsnam.errors import GrlsnamInputError
from grlsnam.families import FAMILIES, family_scenes
from grlsnam.generators import generate
from grlsnam.grid_path import feasible_path, segment_clear

GENS = ["gates", "clutter", "sine-corridor"]


@pytest.mark.parametrize("name", GENS)
def test_deterministic_by_seed(name):
    a, b, c = generate(name, 11), generate(name, 11), generate(name, 12)
    assert np.array_equal(a.obstacles, b.obstacles) and np.array_equal(a.start, b.start)
    assert not (a.obstacles.shape == c.obstacles.shape and np.allclose(a.obstacles, c.obstacles))


@pytest.mark.parametrize("name", GENS)
@pytest.mark.parametrize("seed", [0, 5, 23])
def test_solvable_at_min_scale_and_not_trivial(name, seed):
    scene = generate(name, seed)
    r = scene.robot
    assert feasible_path(scene, r.r_min, 0.05) is not None
    assert not segment_clear(scene, scene.start, scene.goal, r.rest_radius)


def test_gates_have_a_gap_between_min_and_rest_diameter():
    for seed in range(6):
        gates = generate("gates", seed).meta["gates"]
        gaps = [g["gap"] for g in gates]
        assert any(0.35 < g < 0.7 for g in gaps), gaps


def test_families_are_disjoint_and_ood_is_harder():
    train = family_scenes("train", 6)
    tid = family_scenes("test-id", 6)
    ood = family_scenes("test-ood", 6)
    seeds = lambda ss: {s.meta["seed"] for s in ss}
    assert not (seeds(train) & seeds(tid)) and not (seeds(tid) & seeds(ood))
    clutter_id = [len(s.obstacles) for s in family_scenes("test-id", 12, generators=["clutter"])]
    clutter_ood = [len(s.obstacles) for s in family_scenes("test-ood", 12, generators=["clutter"])]
    assert np.mean(clutter_ood) > np.mean(clutter_id)
    gap_id = [g["gap"] for s in family_scenes("test-id", 8, generators=["gates"]) for g in s.meta["gates"]]
    gap_ood = [g["gap"] for s in family_scenes("test-ood", 8, generators=["gates"]) for g in s.meta["gates"]]
    assert np.median(gap_ood) < np.median(gap_id)
    assert set(FAMILIES) == {"train", "test-id", "test-ood"}


def test_bad_generator_and_seed():
    with pytest.raises(GrlsnamInputError, match="generator"):
        generate("maze", 0)
    with pytest.raises(GrlsnamInputError, match="seed"):
        generate("gates", -3)
    with pytest.raises(GrlsnamInputError, match="family"):
        family_scenes("valid", 2)
