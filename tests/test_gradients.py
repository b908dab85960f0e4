"""Gradients proven right (issue: foundation §4): tape vs finite differences in float64,
forces = -grad(energy), Warp vs an independent torch implementation, and the torch bridge."""

import numpy as np
import pytest
import torch
import warp as wp

from grlsnam.physics import bridge
from grlsnam.physics import gradcheck as gc
from grlsnam import physics as ph


@pytest.mark.parametrize("term", gc.ENERGY_TERMS)
def test_energy_gradients(term):
    r = gc.check_energy_term(term)
    assert r.grad_norm > 0, "the check must exercise a non-zero gradient"
    assert r.passed, f"{r.name}: rel error {r.rel_error:.2e}"


def test_raster_barrier_gradient():
    r = gc.check_energy_term("barrier", with_raster=True)
    assert r.grad_norm > 0 and r.passed, r


@pytest.mark.parametrize("raster", [False, True])
def test_forces_are_minus_energy_gradient(raster):
    r = gc.check_forces_are_minus_gradient(raster)
    assert r.passed, r


def test_goal_on_every_sample_is_a_consistent_energy_and_force():
    """Algorithm 1 line 9's form: E_goal = sum_j w_j E(X_j - x_g) has its tape gradient, the
    hand-written forces are its negative gradient, and it differs from the centre form (the ring's
    extent enters: a sample-averaged quadratic adds the ring's spread around the centre)."""
    for r in (gc.check_energy_term("goal", goal_per_sample=True), gc.check_forces_are_minus_gradient(goal_per_sample=True)):
        assert r.grad_norm > 0 and r.passed, r
    e = {}
    for per_sample in (False, True):
        model = ph.RingModel(ph.RingParams(), wp.float64, goal_per_sample=per_sample)
        world = gc.check_scene(model, False)
        st = gc.check_state(model, world.batch)
        ctrl = ph.RingControls.constant(model, world.batch, world.n_max, goal=gc.CHECK_GOALS)
        e[per_sample] = ph.energies(model, world, st, ctrl)["goal"]
    assert np.all(np.abs(e[True] - e[False]) > 1e-4)


def test_force_jacobian_with_friction():
    r = gc.check_force_jacobian()
    assert r.passed, r


def test_six_step_rollout_gradient():
    r = gc.check_rollout(6)
    assert r.n_inputs > 100 and r.passed, r


def test_barrier_derivative():
    assert gc.check_barrier().passed


def test_gradcheck_detects_a_wrong_gradient():
    """The harness is not vacuous: a deliberately wrong gradient fails it."""
    model = ph.RingModel(ph.RingParams(), wp.float64)
    x = wp.array([0.3, 0.2], dtype=wp.float64)
    wrong = [np.array([1.0, 1.0])]  # true gradient of sum(x^2) is 2x
    r = gc.compare("wrong", [x], wrong, lambda: float(np.sum(x.numpy() ** 2)), 1e-6)
    assert not r.passed and model is not None


def test_float32_build_matches_float64():
    vals = {}
    for dtype in (wp.float32, wp.float64):
        model = ph.RingModel(ph.RingParams(), dtype)
        world = gc.check_scene(model, with_raster=True)
        st = gc.check_state(model, world.batch, momenta=True)
        ctrl = ph.RingControls.constant(model, world.batch, world.n_max, goal=gc.CHECK_GOALS)
        vals[dtype] = ph.energies(model, world, st, ctrl)["hamiltonian"]
    assert np.allclose(vals[wp.float32], vals[wp.float64], rtol=1e-4)


def test_float32_rollout_gradient_matches_float64():
    """The hand-written contact adjoint exists once per scalar type: the float32 build's tape
    gradients (state and alpha) agree with the float64 ones to float32 precision."""
    grads = {}
    for dtype in (wp.float32, wp.float64):
        model = ph.RingModel(ph.RingParams(), dtype)
        world = gc.check_scene(model, with_raster=True)
        st = gc.check_state(model, world.batch, momenta=True)
        ctrl = ph.RingControls.constant(model, world.batch, world.n_max, goal=gc.CHECK_GOALS, requires_grad=True)
        roll = ph.RingRollout(model, world, ctrl, 4, requires_grad=True)
        roll.initial.copy_from(st)
        ref = wp.zeros(world.batch, dtype=model.vec)
        loss = wp.zeros(1, dtype=model.dtype, requires_grad=True)
        roll.run_with_tracking_loss(ref, loss)
        roll.tape.backward(loss=loss)
        grads[dtype] = [roll.initial.center.grad.numpy().astype(float), roll.initial.p_center.grad.numpy().astype(float),
                        ctrl.alpha.grad.numpy().astype(float)]
    for g32, g64 in zip(grads[wp.float32], grads[wp.float64]):
        assert np.abs(g64).max() > 0
        assert np.abs(g32 - g64).max() <= 1e-4 * np.abs(g64).max()


def _torch_reference_inputs(model, world, ctrl):
    from eval.bench.torch_ring import torch_obstacles

    f = lambda a: torch.tensor(a.numpy().astype(np.float64))
    obs = torch_obstacles(world)
    return obs, f(ctrl.alpha), f(ctrl.goal), f(ctrl.beta), f(ctrl.lam), f(ctrl.mu), f(ctrl.port)


def test_warp_matches_independent_torch_implementation():
    """The plain step (no conservative advancement: the torch twin is the authors' physics)."""
    from eval.bench.torch_ring import TorchRing

    model = ph.RingModel(ph.RingParams(safe_step=0), wp.float64)
    world = gc.check_scene(model, with_raster=False)
    st = gc.check_state(model, world.batch, momenta=True)
    ctrl = ph.RingControls.constant(model, world.batch, world.n_max, goal=gc.CHECK_GOALS, port=(0.1, 0.2))
    obs, alpha, goal, beta, lam, mu, port = _torch_reference_inputs(model, world, ctrl)
    tr = TorchRing(model)
    tst = {k: torch.tensor(v) for k, v in st.numpy().items()}
    pot, _ = tr.potential(tst["center"], tst["theta"], tst["scale"], tst["psi"], obs, alpha, goal, beta, lam)
    assert np.allclose(pot.numpy(), ph.energies(model, world, st, ctrl)["potential"], rtol=1e-12)
    out = ph.RingState.zeros(model, world.batch)
    ph.launch_step(model, world, st, ctrl, ph.StepScratch.zeros(model, world.batch), out,
                   wp.zeros(world.batch, dtype=wp.int32))
    ref = tr.step(tst, obs, alpha, goal, beta, lam, mu, port, create_graph=False)
    for k, v in out.numpy().items():
        assert np.allclose(v, ref[k].detach().numpy(), rtol=1e-10, atol=1e-12), k


def test_bridge_passes_torch_gradcheck():
    model = ph.RingModel(ph.RingParams(), wp.float64)
    world = gc.check_scene(model, with_raster=False)
    engine = bridge.RolloutEngine(model, world, goal=gc.CHECK_GOALS, horizon=3)
    b, n = world.batch, model.params.n_ctrl
    g = torch.Generator().manual_seed(0)

    def t(*shape, mean=0.0, sd=0.05):
        return (mean + sd * torch.randn(*shape, generator=g, dtype=torch.float64)).requires_grad_()

    init = [t(b, 2), t(b), t(b, mean=1.0), t(b, n, 2, sd=0.01), t(b, 2), t(b), t(b), t(b, n, 2, sd=0.01)]
    ctrl = [t(b, mean=2.0), t(b, mean=1.0), t(b, world.n_max, mean=1.5), t(b, mean=0.1), t(b, 2)]
    fn = lambda *a: bridge.WarpRollout.apply(engine, *a)
    assert torch.autograd.gradcheck(fn, init + ctrl, eps=1e-6, atol=1e-7, rtol=1e-5)


def test_bridge_training_step_reduces_loss():
    """Gradients through the bridge are usable by a torch optimiser (beta pulls the ring to a target)."""
    model = ph.RingModel(ph.RingParams(), wp.float64)
    world = ph.RingWorld.build(model, [np.zeros((0, 3))])
    engine = bridge.RolloutEngine(model, world, goal=(1.0, 0.0), horizon=5)
    z = lambda *s: torch.zeros(*s, dtype=torch.float64)
    init = dict(center=z(1, 2), theta=z(1), scale=torch.ones(1, dtype=torch.float64), psi=z(1, 20, 2),
                p_center=z(1, 2), p_theta=z(1), p_scale=z(1), p_psi=z(1, 20, 2))
    log_beta = torch.zeros(1, dtype=torch.float64, requires_grad=True)
    opt = torch.optim.Adam([log_beta], lr=0.2)
    losses = []
    for _ in range(8):
        ctrl = dict(beta=torch.exp(log_beta), lam=torch.ones(1, dtype=torch.float64),
                    alpha=torch.ones(1, 1, dtype=torch.float64), mu=torch.full((1,), 0.1, dtype=torch.float64),
                    port=z(1, 2))
        out = bridge.warp_rollout(engine, init, ctrl)
        loss = ((out["center"][-1] - torch.tensor([0.05, 0.0], dtype=torch.float64)) ** 2).sum()
        opt.zero_grad()
        loss.backward()
        opt.step()
        losses.append(loss.item())
    assert losses[-1] < 0.5 * losses[0]


def test_recorded_tape_replays_the_tape_exactly():
    """RecordedTape: the same forward values and gradients as running and back-propagating the
    tape, bit for bit, also after the inputs change in place."""
    model = ph.RingModel(ph.RingParams(n_samples=32), wp.float64)
    rng = np.random.default_rng(2)
    circles = [np.column_stack([rng.uniform(-1, 1, (5, 2)) * 1.2, rng.uniform(0.1, 0.2, 5)]) for _ in range(3)]
    world = ph.RingWorld.build(model, circles)
    ctrl = ph.RingControls.constant(model, 3, world.n_max, goal=(2.0, 0.5), requires_grad=True)
    roll = ph.RingRollout(model, world, ctrl, 4, requires_grad=True)
    ref = wp.zeros(3, dtype=model.vec)
    loss = wp.zeros(1, dtype=model.dtype, requires_grad=True)

    def taped():
        roll.run_with_tracking_loss(ref, loss)
        roll.tape.zero()
        roll.tape.backward(loss=loss)
        return loss.numpy().copy(), roll.initial.center.grad.numpy().copy(), ctrl.alpha.grad.numpy().copy()

    roll.initial.assign(center=rng.normal(0, 0.05, (3, 2)), p_center=rng.normal(0, 0.3, (3, 2)))
    want = taped()
    rec = roll.recorded(zero_first=[loss])
    for _ in range(2):  # replaying twice must not accumulate anything
        rec.forward()
        rec.zero()
        rec.backward(loss)
        got = (loss.numpy(), roll.initial.center.grad.numpy(), ctrl.alpha.grad.numpy())
        for a, b in zip(want, got):
            assert np.array_equal(a, b)
    assert np.any(want[2] != 0)  # alpha gets a gradient: the barrier is active
    # new inputs written in place: the replay follows them, as a fresh tape does
    roll.initial.center.assign(rng.normal(0, 0.05, (3, 2)))
    rec.forward()
    rec.zero()
    rec.backward(loss)
    got = (loss.numpy().copy(), roll.initial.center.grad.numpy().copy())
    want = taped()
    assert np.array_equal(got[0], want[0]) and np.array_equal(got[1], want[1])
    with pytest.raises(Exception, match="requires_grad"):
        ph.RingRollout(model, world, ctrl, 2).recorded()
