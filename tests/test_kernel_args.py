"""Each kernel's arguments are declared once (warp_kernels.types groups); the declarations match
the kernels' parameters, and the launch lists of grlsnam.physics pass each named array where the
kernel expects it (two same-typed arrays swapped in either place fail here)."""

import numpy as np
import pytest
import warp as wp

from grlsnam import physics as ph
from grlsnam.physics import model as physics_model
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
    assert wt.names(wt.STATE) == list(STATE_FIELDS)


@wp.kernel
def _probe_kernel(first: wp.array(dtype=float), second: wp.array(dtype=float)):
    i = wp.tid()
    second[i] = first[i]


def test_a_swapped_declaration_is_refused():
    with pytest.raises(TypeError, match="differ from its parameters"):
        wt.overload_all(_probe_kernel, ("second", "aT"), ("first", "aT"))


def _check_launch(args, sources):
    """Each argument of the launch whose name some source has is that source's very array."""
    names = wt.ARGUMENTS[args["kernel"].key]
    passed = list(args["inputs"]) + list(args["outputs"])
    assert len(passed) == len(names)
    checked = 0
    for name, arr in zip(names, passed):
        for src in sources:
            if hasattr(src, name) and isinstance(getattr(src, name), wp.array):
                assert arr is getattr(src, name), name
                checked += 1
                break
    return checked


def test_physics_launch_lists_follow_the_declarations():
    model = ph.RingModel(ph.RingParams(), wp.float64)
    world = ph.RingWorld.build(model, [np.array([[1.0, 0.0, 0.3]])], None)
    state = ph.RingState.zeros(model, 1)
    controls = ph.RingControls.constant(model, 1, world.n_max)
    scratch = ph.StepScratch.zeros(model, 1)
    out = ph.RingState.zeros(model, 1)
    numerical = wp.zeros(1, dtype=wp.int32)
    srcs = (model, state, controls, world, scratch)
    assert _check_launch(physics_model._sums_args(model, world, state, controls, scratch), srcs) >= 25
    launches = physics_model._step_launches(model, world, state, controls, scratch, out, numerical)
    assert [_check_launch(a, srcs) for a in launches[:2]] and min(_check_launch(a, srcs) for a in launches[:2]) >= 15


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
    """An independent reference for one launch: the generalized-force kernel's arrays, written out
    by hand in the kernel's parameter order (a wrong StepScratch name map would change them)."""
    model = ph.RingModel(ph.RingParams(), wp.float64)
    world = ph.RingWorld.build(model, [np.array([[1.0, 0.0, 0.3]])], None)
    state, controls = ph.RingState.zeros(model, 1), ph.RingControls.constant(model, 1, world.n_max)
    scratch = ph.StepScratch.zeros(model, 1)
    args = physics_model._forces_args(model, world, state, controls, scratch)
    expected_in = [model.model, model.weights, model.dweights, model.ddweights, model.first,
                   state.center, state.theta, state.scale, state.psi, controls.goal, controls.beta,
                   controls.lam, scratch.area, scratch.soft_sum, *scratch.samples]
    assert len(args["inputs"]) == len(expected_in) and all(a is b for a, b in zip(args["inputs"], expected_in))
    assert all(a is b for a, b in zip(args["outputs"], scratch.forces)) and len(args["outputs"]) == 4
    with pytest.raises(TypeError, match="held by 2"):
        physics_model._declared(model.kernels.forces, 1, 4, model, state, controls, scratch, state)
