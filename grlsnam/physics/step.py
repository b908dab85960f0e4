"""One step of the batched ring dynamics (paper Algorithm 1, eqs. 42-44 and 68-69): the per-step
scratch buffers, the launch lists gathered from each kernel's declared arguments, and the launches
of the contact pass, generalized forces, conservative advancement and symplectic Euler step (plus
the energy report and the state-tracking loss)."""

from __future__ import annotations

import types

import warp as wp

from warp_kernels import types as wt

from .controls import RingControls
from .model import RingModel
from .state import RingState
from .world import RingWorld


class StepScratch:
    """Per-step buffers (one set per step inside a recorded rollout): the energy sums, the
    per-sample forces of the contact pass and the generalized forces, as the kernels' structs."""

    def __init__(self, sums, samples, f, contact, eta, start_gap):
        self.sums = sums          # Sums: area, soft_sum, u_barrier, e_smooth, e_stretch, e_goal_samples (B,)
        self.samples = samples    # Samples: (B, K) vec2 rel, tangent, f_direct, f_tangent, g_area, g_soft, g_a1, g_a2
        self.f = f                # Coords: generalized forces (F_o, tau, F_s, F_psi)
        self.contact = contact    # (B, K) packed contact sums of each sample, kept for the backward replay
        self.eta = eta            # (B,) the step's safe fraction (conservative advancement; data, no gradient)
        self.start_gap = start_gap  # (B,) the sensed clearance of the step's start state (the same pass)

    @classmethod
    def zeros(cls, model: RingModel, batch: int, requires_grad: bool = False) -> "StepScratch":
        T, V, n, k = model.dtype, model.vec, model.params.n_ctrl, model.params.n_samples
        kw = dict(requires_grad=requires_grad)
        sums = types.SimpleNamespace(**{name: wp.zeros(batch, dtype=T, **kw) for name in wt.FIELDS[wt.SUMS]})
        samples = types.SimpleNamespace(**{name: wp.zeros((batch, k), dtype=V, **kw) for name in wt.FIELDS[wt.SAMPLES]})
        forces = types.SimpleNamespace(center=wp.zeros(batch, dtype=V, **kw), theta=wp.zeros(batch, dtype=T, **kw),
                                       scale=wp.zeros(batch, dtype=T, **kw), psi=wp.zeros((batch, n), dtype=V, **kw))
        return cls(wt.make_struct(wt.SUMS, sums, scalar=T), wt.make_struct(wt.SAMPLES, samples, scalar=T),
                   wt.make_struct(wt.COORDS, forces, scalar=T),
                   # values, not differentiated: the replay reads them, the adjoint flows past them
                   wp.zeros((batch, k), dtype=wt.CONTACT_VEC[T]),
                   wp.ones(batch, dtype=T), wp.zeros(batch, dtype=T))

    @classmethod
    def sharing_contact(cls, other: "StepScratch", model: RingModel, batch: int) -> "StepScratch":
        """A scratch that reads ``other``'s contact pass (its sums, per-sample forces and stored
        contact sums) and keeps its own generalized forces, safe fraction and start gap: for a
        second step from the same state under other weights of the goal, friction and port
        (:func:`reusing_contact_launches`)."""
        T, V, n = model.dtype, model.vec, model.params.n_ctrl
        forces = types.SimpleNamespace(center=wp.zeros(batch, dtype=V), theta=wp.zeros(batch, dtype=T),
                                       scale=wp.zeros(batch, dtype=T), psi=wp.zeros((batch, n), dtype=V))
        return cls(other.sums, other.samples, wt.make_struct(wt.COORDS, forces, scalar=T), other.contact,
                   wp.ones(batch, dtype=T), wp.zeros(batch, dtype=T))

    @property
    def kernel_args(self) -> dict:
        return {"sums": self.sums, "samples": self.samples, "f": self.f, "stored": self.contact, "eta": self.eta,
                "start_gap": self.start_gap}

    @property
    def forces(self) -> list:
        """The generalized forces (F_o, tau, F_s, F_psi) as a list of arrays."""
        return wt.struct_arrays(self.f)

    def __getattr__(self, name):
        """A sum or per-sample buffer by its field name (``area``, ..., ``g_a2``), a generalized
        force as ``f_center``, ``f_theta``, ``f_scale``, ``f_psi``."""
        if name in wt.FIELDS[wt.SUMS]:
            return getattr(self.sums, name)
        if name in wt.FIELDS[wt.SAMPLES]:
            return getattr(self.samples, name)
        if name.startswith("f_") and name[2:] in wt.FIELDS[wt.COORDS]:
            return getattr(self.f, name[2:])
        raise AttributeError(f"'StepScratch' object has no attribute {name!r}")

    @property
    def accumulated(self) -> list:
        """The buffers a step adds into: the sums and F_psi (the per-sample forces and F_o,
        tau, F_s are overwritten)."""
        return [*wt.struct_arrays(self.sums), self.f.psi]

    def zero(self):
        """Zero the accumulated buffers."""
        for a in self.accumulated:
            a.zero_()


def _declared(kernel, dim, n_outputs: int, *sources) -> dict:
    """The launch of ``kernel``: each declared argument (``warp_kernels.types.ARGUMENTS``, the
    names its overloads were made from) from the one source whose ``kernel_args`` (or which, as a
    dict) holds it; the last ``n_outputs`` are its outputs. No positional list to keep in step."""
    held = [src if isinstance(src, dict) else src.kernel_args for src in sources]
    values = []
    for n in wt.ARGUMENTS[kernel.key]:   # one holder per name: a same-named argument must not shadow it
        holders = [h for h in held if n in h]
        if len(holders) != 1:
            raise TypeError(f"kernel argument {n!r} is held by {len(holders)} of the launch's sources")
        values.append(holders[0][n])
    return dict(kernel=kernel, dim=dim, inputs=values[:-n_outputs], outputs=values[-n_outputs:])


def _sums_args(model, world, state, controls, scratch):
    return _declared(model.kernels.sums, (world.batch, model.params.n_samples), 2,
                     model, state, world, controls, scratch)


def _contact_args(model, world, state, controls, scratch):
    return _declared(model.kernels.contact, (world.batch, model.params.n_samples), 3,
                     model, state, world, controls, scratch)


def _forces_args(model, world, state, controls, scratch):
    return _declared(model.kernels.forces, world.batch, 1, model, state, controls, scratch)


def _fraction_args(model, world, state, controls, scratch, impulse):
    return _declared(model.kernels.step_fraction, world.batch, 2, model, state, controls, scratch, world,
                     {"impulse": impulse})


def _euler_args(model, world, state, controls, scratch, out, numerical, impulse):
    return _declared(model.kernels.euler, world.batch, 3, model, state, controls, scratch,
                     {"impulse": impulse, "q_out": out.q, "p_out": out.p, "numerical": numerical})


def _step_launches(model, world, state, controls, scratch, out, numerical, impulse=None):
    """The four launches of one step: contact pass, generalized forces, the safe fraction of the
    step (conservative advancement: data for the adjoint, so it has none) and symplectic Euler
    (with the centre's momentum impulse ``impulse`` (B,) vec, zero if None)."""
    if impulse is None:   # one shared zero per batch size (no allocation per launch)
        impulse = model._zero_impulses.get(world.batch)
        if impulse is None:
            impulse = model._zero_impulses[world.batch] = wp.zeros(world.batch, dtype=model.vec)
    return [_contact_args(model, world, state, controls, scratch), _forces_args(model, world, state, controls, scratch),
            _fraction_args(model, world, state, controls, scratch, impulse),
            _euler_args(model, world, state, controls, scratch, out, numerical, impulse)]


def reusing_contact_launches(model, world, state, controls, scratch, out, numerical) -> list:
    """The launches of a step that reuses the contact pass already in ``scratch`` (a
    :meth:`StepScratch.sharing_contact` scratch, after the other step's launches): the contact
    pass reads the state, the world and the barrier and shape weights (alpha, lambda) only, so a
    step from the same state with those weights shared and another goal weight, friction or port
    (the shape policy's, E.7) needs only the generalized forces, the safe fraction and Euler
    (zero ``scratch.f.psi`` first: the forces add into it)."""
    impulse = model._zero_impulses.get(world.batch)
    if impulse is None:
        impulse = model._zero_impulses[world.batch] = wp.zeros(world.batch, dtype=model.vec)
    return [_forces_args(model, world, state, controls, scratch),
            _fraction_args(model, world, state, controls, scratch, impulse),
            _euler_args(model, world, state, controls, scratch, out, numerical, impulse)]


def _has_adjoint(args) -> bool:
    """Whether a launch's kernel was built with a backward (the safe fraction's was not: the step holds
    it fixed), by the kernel's own option, else its module's."""
    kernel = args["kernel"]
    return kernel.options.get("enable_backward", kernel.module.options["enable_backward"])


def launch_sums(model: RingModel, world: RingWorld, state: RingState, controls: RingControls, scratch: StepScratch):
    """Per-sample energy sums of one state (area, soft clearance, barrier, smoothness, stretch)."""
    wp.launch(**_sums_args(model, world, state, controls, scratch))


def launch_forces(model: RingModel, world: RingWorld, state: RingState, controls: RingControls, scratch: StepScratch):
    """Generalized forces of one state (eqs. 42-44) into ``scratch.forces`` (and A, S into
    ``scratch.area``, ``scratch.soft_sum``); ``scratch`` must be zeroed."""
    wp.launch(**_contact_args(model, world, state, controls, scratch))
    wp.launch(**_forces_args(model, world, state, controls, scratch))


def launch_step(model: RingModel, world: RingWorld, state: RingState, controls: RingControls,
                scratch: StepScratch, out: RingState, numerical: wp.array, impulse: wp.array | None = None):
    """One symplectic Euler step ``state -> out`` (3 launches); ``scratch`` must be zeroed;
    ``impulse``: a momentum impulse (B,) on the centres (none if None)."""
    for args in _step_launches(model, world, state, controls, scratch, out, numerical, impulse):
        wp.launch(**args)


def launch_energy(model: RingModel, world: RingWorld, state: RingState, controls: RingControls,
                  scratch: StepScratch, energies: wp.array):
    """Energy report (B, N_ENERGY) of a state; ``scratch`` must be zeroed."""
    launch_sums(model, world, state, controls, scratch)
    wp.launch(**_declared(model.kernels.energy, world.batch, 1, model, state, controls, scratch,
                          {"energies": energies}))


def launch_tracking_loss(model: RingModel, states, ref: wp.array, loss: wp.array, weight: float = 1.0):
    """loss += w (||o - o_ref||^2 + theta^2 + (s - 1)^2 + ||p_o||^2 + sum_i ||psi_i||^2) summed over
    ``states`` and robots (``warp_kernels.trajectory_loss``: gradient checks, benchmarks, tests)."""
    for st in states:
        wp.launch(model.kernels.tracking, dim=st.center.shape[0], inputs=[st.q, st.p, ref, model.dtype(weight)],
                  outputs=[loss])
