"""Procedural generators: deterministic, solvable at minimum scale, never trivial; families."""

import numpy as np
import pytest

from grlsnam.errors import GrlsnamInputError
from grlsnam.world.families import FAMILIES, family_scenes
from grlsnam.world.generators import generate
from grlsnam.world.grid_path import feasible_path, segment_clear

GENS = ["gates", "clutter", "sine-corridor", "paper"]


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


def test_paper_world_follows_the_authors_facts():
    """Start (9, 0.2), goal (-1, -0.5); 12-22 circles of radius 0.25-0.80, 3-5 gates of 0.50-0.59 m
    across the corridor and 2-4 intruders; clutter centres in x [-0.5, 9], y [-1.8, 1.8]; no walls
    (bounds = obstacles' extent + 2 m); case 2 (test-ood) has narrower gates and more intruders."""
    from grlsnam.navigation.metrics import paper_workspace

    for seed in range(4):
        s = generate("paper", seed)
        assert np.allclose(s.start, [9.0, 0.2]) and np.allclose(s.goal, [-1.0, -0.5])
        c = s.obstacles
        assert 12 <= len(c) <= 22 and np.all((c[:, 2] >= 0.25) & (c[:, 2] <= 0.80))
        gates = s.meta["gates"]
        assert 3 <= len(gates) <= 5 and all(0.50 <= g["gap"] <= 0.59 for g in gates)
        assert 2 <= s.meta["n_intruders"] <= 4
        clutter = c[2 * len(gates) + s.meta["n_intruders"]:]
        assert np.all((clutter[:, 0] >= -0.5) & (clutter[:, 0] <= 9.0) & (np.abs(clutter[:, 1]) <= 1.8))
        lo, hi = paper_workspace(s)
        assert np.allclose(np.concatenate([lo, hi]), s.bounds)  # no walls: the bounds are extent + 2 m
        for g in gates:  # each gate is two circles whose surfaces are the stated gap apart
            d = np.linalg.norm(c[:, :2] - [g["x"], g["y"]], axis=1) - c[:, 2]
            assert np.sum(np.abs(d - g["gap"] / 2) < 1e-9) >= 2
    ood = [g["gap"] for s in family_scenes("test-ood", 3, generators=["paper"]) for g in s.meta["gates"]]
    case2 = FAMILIES["test-ood"]["configs"]["paper"]
    assert case2.gap == (0.42, 0.50) and case2.n_intruders == (4, 6) and max(ood) <= 0.50
    assert min(s.meta["n_intruders"] for s in family_scenes("test-ood", 3, generators=["paper"])) >= 4
