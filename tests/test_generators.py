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
    """Their generator's rules (scripts/ring_dataset_maxmin.py): start (9, 0.2), goal (-1, -0.5);
    circles of radius 0.25-0.80, at most 22 in case 1 and 29 in case 2, each 0.08 m clear of every
    other and r + 0.9 m clear of the start and the goal; gates of two circles whose surfaces are
    their target gap + 2 x 0.012 m apart (case 1: 0.70-0.80 x 0.70 + 0.01-0.03 m); clutter only
    outside the corridor; no walls (bounds = the extent of obstacles, start and goal + 2 m)."""
    for case, family in ((1, "test-id"), (2, "test-ood")):
        assert FAMILIES[family]["configs"]["paper"].case == case
        counts = []
        for s in family_scenes(family, 6, generators=["paper"]):
            assert np.allclose(s.start, [9.0, 0.2]) and np.allclose(s.goal, [-1.0, -0.5])
            c = s.obstacles
            counts.append(len(c))
            assert len(c) <= (22 if case == 1 else 29) and np.all((c[:, 2] >= 0.25) & (c[:, 2] <= 0.80))
            d = np.linalg.norm(c[:, None, :2] - c[None, :, :2], axis=-1) - c[:, None, 2] - c[None, :, 2]
            assert np.all(d[~np.eye(len(c), dtype=bool)] >= 0.08 - 1e-9)
            for end in (s.start, s.goal):
                assert np.all(np.linalg.norm(c[:, :2] - end, axis=1) >= c[:, 2] + 0.9 - 1e-9)
            lo, hi = (0.524, 0.614) if case == 1 else (0.489, 0.694)
            posts = np.zeros(len(c), bool)
            for g in s.meta["gates"]:   # two circles whose surfaces are the gap apart
                assert lo - 1e-9 <= g["gap"] <= hi + 1e-9
                at = np.abs(np.linalg.norm(c[:, :2] - [g["x"], g["y"]], axis=1) - c[:, 2] - g["gap"] / 2) < 1e-6
                assert at.sum() >= 2
                posts |= at
            # every circle that is not a gate post keeps out of the corridor
            line, hw = s.meta["corridor"], s.meta["corridor_half_width"]
            to_line = np.min(np.linalg.norm(c[~posts, None, :2] - line[None], axis=-1), axis=1) - c[~posts, 2]
            assert np.all(to_line >= hw - 1e-9)
            ext = np.vstack([c[:, :2] - c[:, 2:3], c[:, :2] + c[:, 2:3], [s.start], [s.goal]])
            assert np.allclose(s.bounds, np.concatenate([ext.min(0) - 2.0, ext.max(0) + 2.0]))
        assert min(counts) >= (12 if case == 1 else 16)


def test_paper_e1_placement(exact_starts):
    """e1.py's draw: start in x [0, 8], y [-3, -2], goal in x [0, 8], y [2, 3] on case-2 worlds;
    the ring starts as large as fits (start_scale), clear of everything by START_MARGIN, and where
    it does not fit at rest it starts squeezed instead of the scene being refused."""
    from grlsnam.world.generators import START_MARGIN

    scenes = family_scenes("test-id", 12, generators=["paper-e1"])
    for s in scenes:
        assert s.meta["case"] == 2 and s.meta["placement"] == "e1"
        assert 0 <= s.start[0] <= 8 and -3 <= s.start[1] <= -2 and 0 <= s.goal[0] <= 8 and 2 <= s.goal[1] <= 3
        assert s.robot.s_min <= s.start_scale <= 1.0
        clear = float(s.clearance(s.start)[0])
        assert clear >= s.start_radius + START_MARGIN - 1e-9
        if s.start_scale < 1.0:   # as large as fits: no larger start would keep the margin
            assert clear == pytest.approx(s.start_radius + START_MARGIN, abs=1e-9)
    assert any(s.start_scale < 1.0 for s in scenes)


PAPER_APPROX_0 = (20, 8.25366874534071)   # generate("paper", 0) before the rename: circles, sum of radii


def test_paper_approx_keeps_its_scenes():
    """The earlier approximation (the shipped meta-policies' training data) draws what it drew when it
    was called ``paper``: the same circles as recorded then."""
    s = generate("paper-approx", 0)
    assert len(s.obstacles) == PAPER_APPROX_0[0] and s.obstacles[:, 2].sum() == pytest.approx(PAPER_APPROX_0[1], abs=1e-12)
