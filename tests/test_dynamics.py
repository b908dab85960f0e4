"""Symplectic Euler dynamics: dissipation, bounds, robustness, determinism, the squeeze demo."""

import numpy as np
import warp as wp

from grlsnam import physics as ph
from grlsnam.demo import doorway_scene, run_squeeze


def _free_world(model, batch=1):
    return ph.RingWorld.build(model, [np.zeros((0, 3))] * batch)


def test_hamiltonian_decreases_without_port():
    model = ph.RingModel(ph.RingParams(), wp.float64)
    world = ph.RingWorld.build(model, [np.array([[0.9, 0.3, 0.25], [-0.2, -0.9, 0.3]])])
    ctrl = ph.RingControls.constant(model, 1, world.n_max, goal=(0.4, 0.1))
    sim = ph.RingSimulator(model, world, ctrl)
    rng = np.random.default_rng(0)
    sim.state.assign(p_center=[[0.6, -0.3]], p_theta=[0.2], p_scale=[0.1], psi=rng.normal(0, 0.01, (1, 20, 2)))
    h = []
    for _ in range(300):
        h.append(ph.energies(model, world, sim.state, ctrl)["hamiltonian"][0])
        sim.step()
    h = np.array(h)
    assert h[-1] < 0.5 * h[0]
    assert np.max(np.diff(h)) < 1e-3 * h[0], "discrete H may wiggle, but not grow"


def test_scale_stays_within_bounds_and_state_finite_under_violent_input():
    model = ph.RingModel(ph.RingParams())
    world = ph.RingWorld.build(model, [np.array([[0.0, 0.0, 0.3]]), np.array([[0.3, 0.0, 0.5]])])
    ctrl = ph.RingControls.constant(model, 2, world.n_max, goal=(50.0, 0.0), beta=50.0)
    sim = ph.RingSimulator(model, world, ctrl)
    sim.state.assign(p_scale=[-40.0, 40.0], p_center=[[100.0, 0.0], [-100.0, 5.0]])  # start deep inside obstacles
    for _ in range(200):
        st = sim.step()
        s = st.scale.numpy()
        assert np.all(s >= 0.5 - 1e-6) and np.all(s <= 1.5 + 1e-6)
        for arr in st.arrays:
            assert np.all(np.isfinite(arr.numpy()))


def test_non_finite_input_is_counted_not_propagated():
    model = ph.RingModel(ph.RingParams())
    world = _free_world(model, 2)
    ctrl = ph.RingControls.constant(model, 2, world.n_max)
    ctrl.port.assign(np.array([[np.inf, 0.0], [0.0, 0.0]]))
    sim = ph.RingSimulator(model, world, ctrl)
    before = sim.state.numpy()
    sim.step(3)
    after = sim.state.numpy()
    assert sim.numerical.numpy().tolist() == [1, 0]
    assert np.array_equal(after["center"][0], before["center"][0])
    for arr in after.values():
        assert np.all(np.isfinite(arr))


def test_inactive_robots_are_frozen():
    model = ph.RingModel(ph.RingParams())
    world = _free_world(model, 2)
    ctrl = ph.RingControls.constant(model, 2, world.n_max, goal=(1.0, 1.0))
    ctrl.active.assign(np.array([1, 0], dtype=np.int32))
    sim = ph.RingSimulator(model, world, ctrl)
    sim.step(20)
    c = sim.state.center.numpy()
    assert np.linalg.norm(c[0]) > 1e-3 and np.all(c[1] == 0)


def test_same_seed_same_bits():
    def run():
        model = ph.RingModel(ph.RingParams())
        rng = np.random.default_rng(7)
        world = ph.RingWorld.build(model, [np.column_stack([rng.uniform(-1, 1, (5, 2)) * 1.5, rng.uniform(0.1, 0.3, 5)])])
        ctrl = ph.RingControls.constant(model, 1, world.n_max, goal=(2.0, 0.0))
        sim = ph.RingSimulator(model, world, ctrl)
        sim.step(100)
        return sim.state.numpy()

    a, b = run(), run()
    for k in a:
        assert np.array_equal(a[k], b[k]), k


def test_rollout_records_one_state_per_step():
    model = ph.RingModel(ph.RingParams())
    world = _free_world(model)
    ctrl = ph.RingControls.constant(model, 1, world.n_max, goal=(1.0, 0.0))
    roll = ph.RingRollout(model, world, ctrl, horizon=4)
    roll.run()
    xs = [st.center.numpy()[0, 0] for st in roll.states]
    assert len(roll.states) == 5 and all(b > a for a, b in zip(xs, xs[1:]))
    sim = ph.RingSimulator(model, world, ctrl)
    sim.step(4)
    assert np.allclose(sim.state.center.numpy(), roll.states[-1].center.numpy())


def test_ring_squeezes_through_gap_narrower_than_rest_diameter():
    scene = doorway_scene(gap=0.5)
    assert 0.5 < 2 * scene.robot.rest_radius
    rec = run_squeeze(scene, steps=500, record_every=5, progress=False)
    centers = np.array(rec["center"])
    scale = np.array(rec["scale"])
    assert centers[-1, 0] > 2.2 + 0.35, "the ring got through the doorway"
    in_gap = np.abs(centers[:, 0] - 2.2) < 0.15
    assert in_gap.any() and scale[in_gap].min() < 0.8
    assert min(rec["clearance"]) > 0, "no penetration"
    assert rec["numerical"] == 0


def test_write_and_set_from_equal_assign_and_copy():
    """physics.write (the step loop's in-place writes) stores what assign stores, cast alike
    (float64 -> float32, bool -> int32, (B, 2) rows -> vec2); RingState.set_from what copy_from copies."""
    rng = np.random.default_rng(0)
    model = ph.RingModel(ph.RingParams(), wp.float32)
    for dtype, shape, values in ((wp.float32, 3, rng.normal(size=3)), (wp.vec2, 3, rng.normal(size=(3, 2))),
                                 (wp.int32, 3, np.array([True, False, True]))):
        a, b = wp.zeros(shape, dtype=dtype), wp.zeros(shape, dtype=dtype)
        ph.write(a, values)
        b.assign(values.astype(np.int32) if dtype is wp.int32 else values)
        assert np.array_equal(a.numpy(), b.numpy()) and np.any(a.numpy() != 0)
    c = wp.zeros(4, dtype=wp.float32)
    ph.write(c, 0.25)   # a scalar fills the array
    assert np.all(c.numpy() == 0.25)
    src = ph.RingState.zeros(model, 2).assign(center=rng.normal(size=(2, 2)), psi=rng.normal(size=(2, 20, 2)),
                                              p_theta=rng.normal(size=2))
    fast, plain = ph.RingState.zeros(model, 2), ph.RingState.zeros(model, 2)
    fast.set_from(src)
    plain.copy_from(src)
    for f in ph.STATE_FIELDS:
        assert np.array_equal(getattr(fast, f).numpy(), getattr(plain, f).numpy())
    assert np.any(fast.psi.numpy() != 0)


def test_prepared_queries_follow_their_arrays_in_place():
    """PreparedQuery (the navigator's per-step clearance and goal-force launches, prepared once)
    answers what the plain functions answer after the state, the world and the controls change in
    place, call after call: a query bound to stale or wrong arrays (the other buffer's state, the
    other world) would keep an old answer."""
    rng = np.random.default_rng(2)
    model = ph.RingModel(ph.RingParams(), wp.float64)
    world = ph.RingWorld.build(model, [np.array([[0.9, 0.3, 0.25]]), np.array([[-0.8, 0.1, 0.3]])])
    other = ph.RingWorld.build(model, [np.array([[0.0, 0.9, 0.2]]), np.array([[0.0, -0.9, 0.2]])])
    ctrl = ph.RingControls.constant(model, 2, world.n_max, goal=(0.4, 0.1))
    sim = ph.RingSimulator(model, world, ctrl)
    queries = {id(s): (ph.PreparedQuery.min_clearance(model, world, s), ph.PreparedQuery.min_clearance(model, other, s),
                       ph.PreparedQuery.goal_force(model, s, ctrl)) for s in sim.buffers}
    answers = []
    for step in range(6):
        sim.state.assign(center=rng.uniform(-0.3, 0.3, (2, 2)), theta=rng.uniform(-1, 1, 2))
        ph.write(ctrl.beta, rng.uniform(1, 4, 2))
        if step == 3:   # the world rewritten in place, as sensing does
            ph.write(world.obs_center, rng.uniform(-1, 1, (2, world.n_max, 2)))
        clear, clear_other, f_goal = queries[id(sim.state)]
        np.testing.assert_array_equal(clear(), ph.min_clearance(model, world, sim.state))
        np.testing.assert_array_equal(clear_other(), ph.min_clearance(model, other, sim.state))
        np.testing.assert_array_equal(f_goal(), ph.goal_force(model, sim.state, ctrl))
        answers.append(clear().copy())
        sim.step()
    assert len({a.tobytes() for a in answers}) == len(answers), "every call answered anew"


def test_an_impulse_moves_the_centre_momentum_by_itself():
    """The Euler step's impulse (the teacher's velocity kicks) adds to the centre momentum and
    nothing else: the same step with and without it differs by the impulse in p_o, by tau/m times
    it in the centre, and not at all in theta, scale or shape."""
    model = ph.RingModel(ph.RingParams(), wp.float64)
    world = ph.RingWorld.build(model, [np.array([[0.9, 0.3, 0.25]])] * 2)
    ctrl = ph.RingControls.constant(model, 2, world.n_max, goal=(0.4, 0.1))
    start = ph.RingState.zeros(model, 2).assign(p_center=[[0.3, -0.1], [0.0, 0.2]])
    kick = np.array([[0.05, -0.02], [-0.01, 0.03]])
    outs = []
    for imp in (None, wp.array(kick, dtype=model.vec)):
        out = ph.RingState.zeros(model, 2)
        ph.launch_step(model, world, start, ctrl, ph.StepScratch.zeros(model, 2), out, wp.zeros(2, dtype=wp.int32), imp)
        outs.append(out)
    a, b = outs
    np.testing.assert_allclose(b.p_center.numpy() - a.p_center.numpy(), kick, rtol=1e-12, atol=1e-15)
    tau, m = model.params.dt, model.params.mass_center
    np.testing.assert_allclose(b.center.numpy() - a.center.numpy(), kick * tau / m, rtol=1e-9, atol=1e-15)
    for f in ("theta", "scale", "psi", "p_theta", "p_scale", "p_psi"):
        assert np.array_equal(getattr(a, f).numpy(), getattr(b, f).numpy()), f
