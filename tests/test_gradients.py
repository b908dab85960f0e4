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
    goal = (torch.tensor(gc.CHECK_GOALS) + 0.05 * torch.randn(b, 2, generator=g, dtype=torch.float64)).requires_grad_()
    ctrl = [t(b, mean=2.0), t(b, mean=1.0), t(b, world.n_max, mean=1.5), t(b, mean=0.1), t(b, 2), goal]
    assert [name for name in bridge.CONTROL_INPUTS] == ["beta", "lam", "alpha", "mu", "port", "goal"]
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


def _bridge_setup(horizon=6):
    model = ph.RingModel(ph.RingParams(), wp.float64)
    world = gc.check_scene(model, with_raster=False)
    engine = bridge.RolloutEngine(model, world, goal=gc.CHECK_GOALS, horizon=horizon)
    state = gc.check_state(model, world.batch, momenta=True)
    b = world.batch
    full = lambda shape, v: torch.full(shape, v, dtype=torch.float64)
    controls = {"beta": full((b,), 2.0), "lam": full((b,), 1.0), "alpha": full((b, world.n_max), 1.5),
                "mu": full((b,), 0.1), "port": torch.tensor([[0.3, -0.2]] * b, dtype=torch.float64)}
    return model, world, engine, state, controls


def test_goal_gradient_through_the_bridge_matches_finite_differences():
    """d ||c_T - x_g|| / d x_g through warp_rollout (the direct term and the dynamics') against
    central differences of rollouts whose goal is moved (a fresh engine each), float64. The goal
    used to be fixed in the engine: its gradient missed the dynamics' part."""
    model, world, engine, state, controls = _bridge_setup(20)   # 20 steps: the goal moves the ring
    initial = bridge.initial_from_state(state)

    def distance(goal, eng):
        out = bridge.warp_rollout(eng, initial, {**controls, "goal": goal})
        return torch.linalg.norm(out["center"][-1] - goal, dim=-1).sum()

    goal = torch.tensor(gc.CHECK_GOALS, requires_grad=True)
    distance(goal, engine).backward()
    with torch.no_grad():
        c_T = bridge.warp_rollout(engine, initial, controls)["center"][-1].numpy()
    eps = 1e-6
    fd = np.zeros_like(gc.CHECK_GOALS)
    for i in np.ndindex(fd.shape):
        val = []
        for sign in (1.0, -1.0):
            moved = gc.CHECK_GOALS.copy()
            moved[i] += sign * eps
            eng = bridge.RolloutEngine(model, world, goal=moved, horizon=engine.horizon)
            with torch.no_grad():   # the physics' goal (the engine's) and the distance's both moved
                val.append(distance(torch.tensor(moved), eng).item())
        fd[i] = (val[0] - val[1]) / (2 * eps)
    # the direct term alone (c_T held fixed, what a goal outside the physics gives) is far off
    direct = (gc.CHECK_GOALS - c_T) / np.linalg.norm(gc.CHECK_GOALS - c_T, axis=1, keepdims=True)
    assert np.linalg.norm(fd - direct) > 0.1 * np.linalg.norm(fd)
    rel = np.linalg.norm(goal.grad.numpy() - fd) / np.linalg.norm(fd)
    assert rel < 1e-6, (goal.grad, fd)


def test_a_missing_goal_is_the_engines():
    """controls without "goal" roll out towards the engine's goal, as before the goal was an input."""
    _, _, engine, state, controls = _bridge_setup(3)
    initial = bridge.initial_from_state(state)
    a = bridge.warp_rollout(engine, initial, controls)
    b = bridge.warp_rollout(engine, initial, {**controls, "goal": torch.tensor(gc.CHECK_GOALS)})
    c = bridge.warp_rollout(engine, initial, {**controls, "goal": torch.tensor(gc.CHECK_GOALS) + 0.5})
    assert all(torch.equal(a[k], b[k]) for k in a)
    assert not torch.equal(a["center"], c["center"])


def test_initial_from_state_is_the_states_rollout():
    """bridge.initial_from_state: copies of every state field, in its dtype, as leaves; the bridge's
    trajectory from them is RingRollout's from the state, bit for bit."""
    model, world, engine, state, controls = _bridge_setup(4)
    initial = bridge.initial_from_state(state, requires_grad=True)
    assert list(initial) == list(bridge.STATE_INPUTS)
    assert all(v.requires_grad and v.is_leaf and v.dtype == torch.float64 for v in initial.values())
    assert not any(v.requires_grad for v in bridge.initial_from_state(state).values())
    out = bridge.warp_rollout(engine, initial, controls)
    ctrl = ph.RingControls.constant(model, world.batch, world.n_max, goal=gc.CHECK_GOALS, port=(0.3, -0.2))
    roll = ph.RingRollout(model, world, ctrl, 4)
    roll.initial.copy_from(state)
    roll.run()
    for name in bridge.OUTPUTS:
        want = np.stack([getattr(st, name).numpy() for st in roll.states])
        assert np.array_equal(out[name].detach().numpy(), want), name
    before = state.center.numpy().copy()
    with torch.no_grad():
        initial["center"] += 1.0
    assert np.array_equal(state.center.numpy(), before)   # copies, not views of the state
    out["center"][-1].sum().backward()
    assert initial["center"].grad is not None and initial["p_center"].grad is not None


def _bad_inputs():
    f64 = lambda *s: torch.zeros(*s, dtype=torch.float64)
    return [
        ("missing", lambda i, c: ({k: v for k, v in i.items() if k != "theta"}, c), "initial['theta']", "missing"),
        ("misspelt", lambda i, c: (i, {**{k: v for k, v in c.items() if k != "beta"}, "bta": c["beta"]}),
         "controls['bta']", "did you mean 'beta'"),
        ("in the wrong dict", lambda i, c: ({**i, "beta": c["beta"]}, c), "initial['beta']", "belongs in controls"),
        ("psi size", lambda i, c: ({**i, "psi": f64(2, 40)}, c), "initial['psi']", "(B, n_ctrl, 2) = (2, 20, 2)"),
        ("alpha size", lambda i, c: (i, {**c, "alpha": f64(2, 1)}), "controls['alpha']", "(B, n_max) = (2, 3)"),
        ("dtype", lambda i, c: ({**i, "center": i["center"].float()}, c), "initial['center']", "torch.float64"),
        ("not a tensor", lambda i, c: (i, {**c, "port": np.zeros((2, 2))}), "controls['port']", "torch.Tensor"),
        ("non-finite", lambda i, c: (i, {**c, "mu": torch.tensor([0.1, float("nan")], dtype=torch.float64)}),
         "controls['mu']", "finite"),
        ("not a dict", lambda i, c: (list(i.values()), c), "initial", "dict"),
    ]


@pytest.mark.parametrize("case, change, field, words", _bad_inputs(), ids=[c[0] for c in _bad_inputs()])
def test_bridge_refuses_bad_inputs_in_one_line(case, change, field, words):
    """A missing, misspelt or misplaced key, a wrong shape or dtype, a non-tensor, a NaN: one line
    naming the entry and what it must be (they were KeyErrors and reshape errors deep inside)."""
    _, _, engine, state, controls = _bridge_setup(2)
    initial, ctrl = change(bridge.initial_from_state(state), controls)
    with pytest.raises(ph.GrlsnamInputError) as err:
        bridge.warp_rollout(engine, initial, ctrl)
    msg = str(err.value)
    assert err.value.field == field and words in msg and "\n" not in msg, msg


def test_float32_checks_check_the_float32_tape():
    """--dtype float32 compares the float32 build's tape (not the float64 one again) with the float64
    differences, under its own tolerance."""
    r64 = gc.check_energy_term("smooth")
    r32 = gc.check_energy_term("smooth", dtype=wp.float32)
    assert r32.dtype == "float32" and r32.tolerance == gc.TOLERANCES["float32"]["energy"]
    assert r32.passed and r32.rel_error > 100 * r64.rel_error and r32.n_inputs == r64.n_inputs
    assert r32.grad_norm == r64.grad_norm   # the same float64 differences
    r = gc.check_rollout(3, dtype=wp.float32)
    assert r.name == "rollout loss, T=3" and r.passed and r.n_inputs == 196   # the goal among the inputs


def test_a_zero_gradient_check_fails():
    """A check whose gradient is 0 proves nothing (any tape gradient of 0 'agrees' with it)."""
    x = wp.array([0.3, 0.2], dtype=wp.float64)
    r = gc.compare("flat", [x], [np.zeros(2)], lambda: 1.0, 1e-6)
    assert r.rel_error == 0.0 and not r.passed


def test_summary_line_counts_and_names_the_worst():
    rows = [gc.CheckResult("a", 1e-9, 1e-6, 4, 1.0), gc.CheckResult("b", 3e-7, 1e-6, 4, 1.0),
            gc.CheckResult("c", 2e-6, 1e-5, 4, 1.0, "float32"), gc.CheckResult("d", 5e-5, 1e-5, 4, 1.0, "float32")]
    line = gc.format_summary(rows)
    assert line == ("3 of 4 checks passed; worst rel. error 3.00e-07 in float64 (b, tolerance 1e-06), "
                    "5.00e-05 in float32 (d, tolerance 1e-05); FAILED: d [float32]")
