"""Ring geometry (eqs. 33-36): B-spline shrink factor, similarity transform, shape offsets, area."""

import numpy as np
import pytest
import warp as wp

from grlsnam import physics as ph
from grlsnam.errors import GrlsnamInputError


def test_undeformed_ring_lies_on_circle_with_bspline_shrink():
    n, k, r = 20, 64, 0.35
    pts = ph.ring_samples([0.0, 0.0], 0.0, 1.0, n_ctrl=n, K=k, rest_radius=r)
    radius = np.linalg.norm(pts, axis=1)
    knot = r * (2 + np.cos(2 * np.pi / n)) / 3
    assert radius.max() == pytest.approx(knot, abs=1e-12)  # samples on knots sit exactly there
    assert radius.min() > knot * 0.9999  # between knots the spline bulges by < 1e-4
    k2 = 80  # a multiple of n: every 4th sample is a knot
    pts2 = ph.ring_samples([0.0, 0.0], 0.0, 1.0, n_ctrl=n, K=k2, rest_radius=r)
    assert np.allclose(np.linalg.norm(pts2[::4], axis=1), knot, atol=1e-12)


def test_similarity_transform():
    base = ph.ring_samples([0, 0], 0.0, 1.0)
    c, th, s = np.array([1.5, -0.7]), 0.8, 0.6
    rot = np.array([[np.cos(th), -np.sin(th)], [np.sin(th), np.cos(th)]])
    assert np.allclose(ph.ring_samples(c, th, s), c + s * base @ rot.T, atol=1e-12)


def test_uniform_shape_offset_translates_in_body_frame():
    psi = np.tile([0.1, -0.05], (20, 1))
    th, s = 0.4, 1.2
    rot = np.array([[np.cos(th), -np.sin(th)], [np.sin(th), np.cos(th)]])
    moved = ph.ring_samples([0, 0], th, s, shape_offsets=psi)
    plain = ph.ring_samples([0, 0], th, s)
    assert np.allclose(moved - plain, s * rot @ np.array([0.1, -0.05]), atol=1e-12)


def test_bad_shape_offsets_rejected():
    with pytest.raises(GrlsnamInputError, match="shape_offsets"):
        ph.ring_samples([0, 0], 0.0, 1.0, shape_offsets=np.zeros((3, 2)))


def test_area_scales_with_square_of_scale():
    model = ph.RingModel(ph.RingParams(), wp.float64)
    world = ph.RingWorld.build(model, [np.zeros((0, 3))] * 2)
    st = ph.RingState.zeros(model, 2).assign(scale=[1.0, 0.5])
    ctrl = ph.RingControls.constant(model, 2, world.n_max)
    e = ph.energies(model, world, st, ctrl)
    assert e["area"][0] == pytest.approx(model.a_ref, rel=1e-12)
    assert e["area"][1] == pytest.approx(0.25 * model.a_ref, rel=1e-12)
    # shoelace area of the 64-gon through the samples: (K/2) sin(2 pi/K) r^2 with r the knot radius
    r = 0.35 * ph.RingParams().shrink
    assert model.a_ref == pytest.approx(32 * np.sin(2 * np.pi / 64) * r**2, rel=1e-4)
    # at rest in free space every shape energy vanishes
    for term in ("smooth", "stretch", "target", "barrier", "kinetic"):
        assert abs(e[term][0]) < 1e-20


def test_min_clearance_known_answer():
    model = ph.RingModel(ph.RingParams(), wp.float64)
    world = ph.RingWorld.build(model, [np.array([[1.0, 0.0, 0.2]])])
    st = ph.RingState.zeros(model, 1)
    d = ph.min_clearance(model, world, st)[0]
    assert d == pytest.approx(1.0 - 0.2 - 0.35 * ph.RingParams().shrink, abs=1e-9)


def test_min_clearance_equals_brute_force_over_all_pairs():
    """The clearance kernel skips square roots that cannot lower the minimum: same answer as all pairs."""
    model = ph.RingModel(ph.RingParams(), wp.float64)
    rng = np.random.default_rng(3)
    circles = [np.column_stack([rng.uniform(-1.5, 1.5, (12, 2)), rng.uniform(0.05, 0.4, 12)]) for _ in range(6)]
    world = ph.RingWorld.build(model, circles)
    st = ph.RingState.zeros(model, 6).assign(center=rng.normal(0, 0.1, (6, 2)), theta=rng.uniform(-1, 1, 6),
                                              scale=rng.uniform(0.6, 1.2, 6))
    got = ph.min_clearance(model, world, st)
    samples = ph.batch_ring_samples(model, st)
    for b in range(6):
        d = np.linalg.norm(samples[b][:, None, :] - circles[b][None, :, :2], axis=2) - circles[b][None, :, 2]
        assert got[b] == pytest.approx(d.min(), abs=1e-12)
    assert np.any(got < 0)  # some rings overlap a circle: negative clearances are found too
