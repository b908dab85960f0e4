"""Each kernel's arguments are declared once (warp_kernels.types: (name, type code) pairs and the
structs that group arrays); the declarations match the kernels' parameters, every struct holds its
owner's very arrays under their own names, and the launch lists of grlsnam.physics pass each named
argument where the kernel expects it (two same-typed arguments swapped in either place fail here)."""

import dataclasses

import numpy as np
import pytest
import warp as wp

from grlsnam import physics as ph
from grlsnam.physics import step as physics_step
from grlsnam.robot import STATE_FIELDS
from warp_kernels import types as wt


def test_every_kernel_declares_its_parameters():
    import warp_kernels.generalized_force, warp_kernels.integrator, warp_kernels.sensor_energy  # noqa: F401,E401
    import warp_kernels.trajectory_loss  # noqa: F401
    assert len(wt.ARGUMENTS) >= 12
    kernels = {k.key: k for k in (ph.ring_sums_kernel, ph.ring_energy_kernel, ph.contact_force_kernel,
                                  ph.generalized_force_kernel, ph.symplectic_euler_kernel, ph.min_clearance_kernel)}
    for key, kernel in kernels.items():
        assert wt.ARGUMENTS[key] == wt.kernel_parameters(kernel)
    coords = wt.FIELDS[wt.COORDS]
    assert [*coords, *("p_" + n for n in coords)] == list(STATE_FIELDS)


@wp.kernel
def _probe_kernel(first: wp.array(dtype=float), second: wp.array(dtype=float)):
    i = wp.tid()
    second[i] = first[i]


def test_a_swapped_declaration_is_refused():
    with pytest.raises(TypeError, match="differ from its parameters"):
        wt.overload_all(_probe_kernel, ("second", "aT"), ("first", "aT"))


def _small(dtype=wp.float64, batch=1):
    model = ph.RingModel(ph.RingParams(), dtype)
    world = ph.RingWorld.build(model, [np.array([[1.0, 0.0, 0.3]])] * batch, None)
    return model, world, ph.RingState.zeros(model, batch), ph.RingControls.constant(model, batch, world.n_max), \
        ph.StepScratch.zeros(model, batch)


def test_every_struct_holds_its_owners_very_arrays():
    """A struct field is the owner's array of that name (prefixed for momenta and forces), not a
    copy and not a neighbour of the same type; in float32 and float64."""
    kinds = set()
    for dtype in (wp.float32, wp.float64):
        model, world, state, controls, scratch = _small(dtype)
        kinds.add(type(state.q))
        owners = [(model.geom, model, ""), (state.q, state, ""), (state.p, state, "p_"),
                  (controls.ctl, controls, ""), (world.struct, world, ""), (scratch.sums, scratch, ""),
                  (scratch.samples, scratch, ""), (scratch.f, scratch, "f_")]
        for struct, owner, prefix in owners:
            fields = list(struct._cls.vars)
            assert len(fields) >= 4
            for name in fields:
                assert getattr(struct, name) is getattr(owner, prefix + name), (type(owner).__name__, name)
        assert state.q is state.q  # built once: a recorded launch keeps pointing at the same arrays
        with pytest.raises(dataclasses.FrozenInstanceError):   # so an array cannot be rebound under it
            state.center = wp.zeros(1, dtype=model.vec)
    assert len(kinds) == 2     # one struct type per scalar type


def test_the_model_struct_holds_the_ring_parameters():
    """The kernels' constants (``model.dt`` ...) are the RingParams values of the same name, and the
    derived ones (a_ref, goal_per_sample) what the model computed."""
    params = ph.RingParams(dt=0.02, k_bulk=7.0, dhat=0.6)
    model = ph.RingModel(params, wp.float64, goal_per_sample=True)
    named = [n for n in wt.FIELDS[wt.MODEL] if hasattr(params, n)]
    assert len(named) == len(wt.FIELDS[wt.MODEL]) - 2
    for n in named:
        assert getattr(model.model, n) == getattr(params, n), n
    assert model.model.a_ref == model.a_ref and model.model.goal_per_sample == 1.0


def test_the_scratch_structs_have_the_shapes_their_kernels_index():
    """Warp checks a field's dtype and ndim; the shapes are the scratch's own: per robot (B,),
    per sample (B, K), F_psi (B, n_ctrl)."""
    model, world, state, controls, scratch = _small(batch=3)
    n, k = model.params.n_ctrl, model.params.n_samples
    assert all(a.shape == (3,) for a in wt.struct_arrays(scratch.sums))
    assert all(a.shape == (3, k) for a in wt.struct_arrays(scratch.samples))
    assert [a.shape for a in scratch.forces] == [(3,), (3,), (3,), (3, n)]
    assert [a.shape for a in wt.struct_arrays(state.p)] == [(3,), (3,), (3,), (3, n)]


def _check_launch(args, sources):
    """Each argument of the launch that some source holds is that source's very object."""
    names = wt.ARGUMENTS[args["kernel"].key]
    passed = list(args["inputs"]) + list(args["outputs"])
    assert len(passed) == len(names)
    checked = 0
    for name, value in zip(names, passed):
        for src in sources:
            held = src if isinstance(src, dict) else src.kernel_args
            if name in held:
                assert value is held[name], name
                checked += 1
                break
    return checked


def test_physics_launch_lists_follow_the_declarations():
    model, world, state, controls, scratch = _small()
    out = ph.RingState.zeros(model, 1)
    numerical = wp.zeros(1, dtype=wp.int32)
    srcs = (model, state, controls, world, scratch)
    assert _check_launch(physics_step._sums_args(model, world, state, controls, scratch), srcs) == 8
    impulse = wp.zeros(1, dtype=model.vec)
    contact, forces, fraction, euler = physics_step._step_launches(model, world, state, controls, scratch, out,
                                                                   numerical, impulse)
    assert _check_launch(contact, srcs) == 10 and _check_launch(forces, srcs) == 7
    assert _check_launch(fraction, srcs + ({"impulse": impulse},)) == 10
    assert fraction["outputs"] == [scratch.eta, scratch.start_gap]
    assert _check_launch(euler, srcs + ({"impulse": impulse, "q_out": out.q, "p_out": out.p,
                                         "numerical": numerical},)) == 10
    assert euler["outputs"] == [out.q, out.p, numerical]
    assert euler["inputs"] == [model.model, state.q, state.p, scratch.f, controls.ctl, impulse, scratch.eta]


def test_the_logged_goal_force_is_the_huber_rule():
    """physics.goal_force (the step log's F_g) against the closed form: quadratic within delta,
    saturating at 2 beta delta beyond; and zero weight, zero force."""
    model = ph.RingModel(ph.RingParams(goal_huber=0.5), wp.float64)
    state = ph.RingState.zeros(model, 3)
    state.assign(center=np.array([[0.0, 0.0], [0.0, 0.0], [1.0, 1.0]]))
    controls = ph.RingControls.constant(model, 3, 1)
    controls.goal.assign(np.array([[0.3, 0.0], [3.0, 4.0], [2.0, 1.0]]))
    controls.beta.assign(np.array([2.0, 1.5, 0.0]))
    f = ph.goal_force(model, state, controls)
    np.testing.assert_allclose(f[0], [2.0 * 2 * 0.3, 0.0], rtol=1e-12)               # 2 beta e
    np.testing.assert_allclose(f[1], 1.5 * 2 * 0.5 * np.array([0.6, 0.8]), rtol=1e-12)  # 2 beta delta e/|e|
    assert np.all(f[2] == 0.0)


def test_a_gathered_launch_equals_the_positional_list_it_replaced():
    """An independent reference for one launch: the generalized-force kernel's arguments, written
    out by hand in the kernel's parameter order (a wrong kernel_args map would change them)."""
    model, world, state, controls, scratch = _small()
    args = physics_step._forces_args(model, world, state, controls, scratch)
    expected_in = [model.model, model.geom, state.q, controls.ctl, scratch.sums, scratch.samples]
    assert len(args["inputs"]) == len(expected_in) and all(a is b for a, b in zip(args["inputs"], expected_in))
    assert args["outputs"] == [scratch.f]
    assert scratch.forces == [scratch.f.center, scratch.f.theta, scratch.f.scale, scratch.f.psi]
    with pytest.raises(TypeError, match="held by 2"):
        physics_step._declared(model.kernels.forces, 1, 1, model, state, controls, scratch, state)
