"""The hyperelastic ring in Warp: model constants, batched worlds, states and T-step rollouts.

Model/state/control split (as in Newton): :class:`RingModel` holds immutable constants and
basis tables; :class:`RingState` one time step of (o, theta, s, psi) and their momenta;
:class:`RingControls` the per-robot energy weights (beta, lambda, alpha_k, alpha_raster),
friction mu, port u and goal; :class:`RingWorld` each robot's obstacles (padded circles plus
an optional raster SDF). :class:`RingRollout` preallocates one state per step so a
``wp.Tape`` can differentiate a loss of the trajectory (DESIGN.md: never reuse buffers).
"""

from __future__ import annotations

import contextlib
import functools
import types
from dataclasses import dataclass

import numpy as np
import warp as wp

import warp_kernels  # noqa: F401  (initialises Warp)
from warp_kernels import types as wt
from warp_kernels.bspline import bspline_basis_kernel, ring_geometry_kernel
from warp_kernels.conservative_advance import step_fraction_kernel
from warp_kernels.distance import min_clearance_kernel, raster_distance_kernel
from warp_kernels.generalized_force import contact_force_kernel, generalized_force_kernel
from warp_kernels.goal import goal_force_kernel
from warp_kernels.integrator import symplectic_euler_kernel
from warp_kernels.ipc_barrier import ipc_barrier_kernel
from warp_kernels.ring_energy import ring_energy_kernel, ring_sums_kernel
from warp_kernels.trajectory_loss import state_tracking_loss_kernel

from ..coefficients import E2_DEFAULTS
from ..errors import GrlsnamInputError
from .recorded_tape import RecordedTape
from ..robot import RING_PARAM_RANGES, STATE_FIELDS, RingParams  # noqa: F401  (re-exported: the public paths)

DTYPES = {"float32": wp.float32, "float64": wp.float64}
NP_DTYPES = {wp.float32: np.float32, wp.float64: np.float64}


class RingModel:
    """Immutable constants and basis tables of one :class:`RingParams` in one scalar type."""

    def __init__(self, params: RingParams = RingParams(), dtype=wp.float32, goal_per_sample: bool = False):
        """``goal_per_sample``: the goal attraction on every sample (Algorithm 1 line 9) instead of
        on the centre (docs/physics.md, "Where the goal force acts", compares the two)."""
        self.params = params
        self.goal_per_sample = bool(goal_per_sample)
        self.dtype = DTYPES.get(dtype, dtype)
        self.vec = wt.VEC2[self.dtype]
        self.np_dtype = NP_DTYPES[self.dtype]
        self._zero_impulses = {}   # batch size -> a (B,) zero impulse, read-only for the kernels
        n, k = params.n_ctrl, params.n_samples
        self.weights = wp.zeros((k, 4), dtype=self.dtype)
        self.dweights = wp.zeros((k, 4), dtype=self.dtype)
        self.ddweights = wp.zeros((k, 4), dtype=self.dtype)
        self.first = wp.zeros(k, dtype=wp.int32)
        wp.launch(bspline_basis_kernel, dim=k, inputs=[n, k, self.dtype(1.0)],
                  outputs=[self.weights, self.dweights, self.ddweights, self.first])
        ang = 2.0 * np.pi * np.arange(n) / n
        rest = params.rest_radius * np.stack([np.cos(ang), np.sin(ang)], axis=1)
        self.rest_np = rest
        self.rest = wp.array(rest, dtype=self.vec)
        # rest-shape references from the dense basis (float64 in numpy)
        dense = [self.dense_basis(w) for w in (self.weights, self.dweights, self.ddweights)]
        a, a1, a2 = (m @ rest for m in dense)
        self.l_ref_np = np.linalg.norm(a1, axis=1)
        self.kappa_ref_np = (a1[:, 0] * a2[:, 1] - a1[:, 1] * a2[:, 0]) / self.l_ref_np**3
        self.a_ref = 0.5 * float(np.sum(a[:, 0] * np.roll(a[:, 1], -1) - a[:, 1] * np.roll(a[:, 0], -1)))
        self.l_ref = wp.array(self.l_ref_np, dtype=self.dtype)
        self.kappa_ref = wp.array(self.kappa_ref_np, dtype=self.dtype)
        values = dict(
            dhat=params.dhat, k_bulk=params.k_bulk, area_alpha=params.area_alpha,
            area_beta=params.area_beta, a_ref=self.a_ref, k_smooth=params.k_smooth,
            k_stretch=params.k_stretch, k_target=params.k_target, soft_kappa=params.soft_kappa,
            soft_dclip=params.soft_dclip, soft_dcap=params.soft_dcap,
            mass_center=params.mass_center, inertia=params.inertia, mass_scale=params.mass_scale,
            mass_shape=params.mass_shape, gamma_center=params.gamma_center,
            gamma_theta=params.gamma_theta, gamma_scale=params.gamma_scale,
            gamma_shape=params.gamma_shape, contact_mu=params.contact_mu, dt=params.dt,
            s_min=params.s_min, s_max=params.s_max, barrier_dc=params.barrier_dc,
            goal_huber=params.goal_huber, goal_per_sample=1.0 if goal_per_sample else 0.0,
            safe_step=float(params.safe_step),
        )
        self.model = wt.make_struct(wt.MODEL, types.SimpleNamespace(**values), scalar=self.dtype)
        self.geom = wt.make_struct(wt.GEOMETRY, self, scalar=self.dtype)
        k = self.kernels = types.SimpleNamespace()
        k.sums = wt.concrete(ring_sums_kernel, self.dtype)
        k.energy = wt.concrete(ring_energy_kernel, self.dtype)
        k.contact = wt.concrete(contact_force_kernel, self.dtype)
        k.forces = wt.concrete(generalized_force_kernel, self.dtype)
        k.euler = wt.concrete(symplectic_euler_kernel, self.dtype)
        k.step_fraction = wt.concrete(step_fraction_kernel, self.dtype)
        k.geometry = wt.concrete(ring_geometry_kernel, self.dtype)
        k.clearance = wt.concrete(min_clearance_kernel, self.dtype)
        k.goal_force = wt.concrete(goal_force_kernel, self.dtype)
        k.tracking = wt.concrete(state_tracking_loss_kernel, self.dtype)

    def dense_basis(self, table) -> np.ndarray:
        """The (K x n_ctrl) matrix of a (K x 4) basis table."""
        k, n = self.params.n_samples, self.params.n_ctrl
        out = np.zeros((k, n))
        w = table.numpy().astype(np.float64)
        first = self.first.numpy()
        for m in range(4):
            np.add.at(out, (np.arange(k), (first + m) % n), w[:, m])
        return out

    @property
    def kernel_args(self) -> dict:
        """The kernels' arguments this model holds: the constants and the geometry struct."""
        return {"model": self.model, "geom": self.geom}


@functools.lru_cache(maxsize=16)
def cached_model(params: RingParams = RingParams(), dtype: str = "float32") -> RingModel:
    return RingModel(params, DTYPES[dtype])


# ----------------------------------------------------------------------------- state


@dataclass(frozen=True)   # the kernels' structs hold these very arrays: write into them, never rebind
class RingState:
    """One time step of B rings: q = (o, theta, s, psi) and p (Warp arrays)."""

    center: wp.array
    theta: wp.array
    scale: wp.array
    psi: wp.array
    p_center: wp.array
    p_theta: wp.array
    p_scale: wp.array
    p_psi: wp.array

    @classmethod
    def zeros(cls, model: RingModel, batch: int, requires_grad: bool = False) -> "RingState":
        n, T, V = model.params.n_ctrl, model.dtype, model.vec
        kw = dict(requires_grad=requires_grad)
        return cls(
            wp.zeros(batch, dtype=V, **kw), wp.zeros(batch, dtype=T, **kw),
            wp.ones(batch, dtype=T, **kw),
            wp.zeros((batch, n), dtype=V, **kw), wp.zeros(batch, dtype=V, **kw),
            wp.zeros(batch, dtype=T, **kw), wp.zeros(batch, dtype=T, **kw),
            wp.zeros((batch, n), dtype=V, **kw),
        )

    @property
    def arrays(self):
        return [getattr(self, f) for f in STATE_FIELDS]

    @functools.cached_property
    def q(self):
        """The configuration (o, theta, s, psi) as the kernels' ``Coords`` struct (the same arrays)."""
        return wt.make_struct(wt.COORDS, self)

    @functools.cached_property
    def p(self):
        """The momenta as a ``Coords`` struct."""
        return wt.make_struct(wt.COORDS, self, prefix="p_")

    @property
    def kernel_args(self) -> dict:
        return {"q": self.q, "p": self.p}

    def assign(self, **values):
        """Copy numpy values into the named fields (shapes must match)."""
        for name, value in values.items():
            arr = getattr(self, name)
            arr.assign(np.asarray(value, dtype=np.float64).reshape(arr.numpy().shape).astype(arr.numpy().dtype))
        return self

    def copy_from(self, other: "RingState"):
        """Copy another state's values in (``wp.copy``: on a tape, the copy is differentiated)."""
        for a, b in zip(self.arrays, other.arrays):
            wp.copy(a, b)

    def set_from(self, other: "RingState"):
        """Copy another state's values in, off any tape (on the CPU in place through the numpy
        views, without ``wp.copy``'s per-call cost; elsewhere ``wp.copy``)."""
        for a, b in zip(self.arrays, other.arrays):
            if a.device.is_cpu and b.device.is_cpu:
                write(a, b.numpy())
            else:
                wp.copy(a, b)

    def numpy(self) -> dict:
        return {f: getattr(self, f).numpy().copy() for f in STATE_FIELDS}


@dataclass(frozen=True)   # the kernels' structs hold these very arrays: write into them, never rebind
class RingControls:
    """Per-robot energy weights and inputs of eq. 45/46: x_g, beta, lambda, alpha_k, mu, u_f."""

    goal: wp.array
    beta: wp.array
    lam: wp.array
    alpha: wp.array
    alpha_raster: wp.array
    mu: wp.array
    port: wp.array
    active: wp.array

    @classmethod
    def constant(cls, model: RingModel, batch: int, n_obstacles: int, goal=(0.0, 0.0), beta=E2_DEFAULTS["beta"],
                 lam=E2_DEFAULTS["lam"], alpha=E2_DEFAULTS["alpha"], mu=E2_DEFAULTS["mu"], port=(0.0, 0.0),
                 requires_grad=False) -> "RingControls":
        """The constant meta-policy of paper E.2 (``grlsnam.coefficients.E2_DEFAULTS``)."""
        T, V = model.dtype, model.vec
        kw = dict(requires_grad=requires_grad)
        col = lambda v: np.broadcast_to(np.asarray(v, dtype=np.float64), (batch,)).copy()
        vec = lambda v: np.broadcast_to(np.asarray(v, dtype=np.float64), (batch, 2)).copy()
        return cls(
            goal=wp.array(vec(goal), dtype=V, **kw),
            beta=wp.array(col(beta), dtype=T, **kw),
            lam=wp.array(col(lam), dtype=T, **kw),
            alpha=wp.array(np.broadcast_to(np.asarray(alpha, dtype=np.float64), (batch, max(n_obstacles, 1))).copy(), dtype=T, **kw),
            alpha_raster=wp.array(col(alpha), dtype=T, **kw),
            mu=wp.array(col(mu), dtype=T, **kw),
            port=wp.array(vec(port), dtype=V, **kw),
            active=wp.array(np.ones(batch, dtype=np.int32), dtype=wp.int32),
        )

    @property
    def arrays(self):
        return [self.goal, self.beta, self.lam, self.alpha, self.alpha_raster, self.mu, self.port]

    @functools.cached_property
    def ctl(self):
        """All but alpha as the kernels' ``Controls`` struct (the same arrays)."""
        return wt.make_struct(wt.CONTROLS, self)

    @property
    def kernel_args(self) -> dict:
        """``alpha`` travels alone: the contact loop's hand-written adjoint writes its gradient
        (warp_kernels.types explains why that cannot be a struct field)."""
        return {"ctl": self.ctl, "alpha": self.alpha}


@dataclass(frozen=True)   # the kernels' structs hold these very arrays: write into them, never rebind
class RingWorld:
    """Each robot's obstacles: up to N circles (padded, with a count) and an optional raster SDF."""

    obs_center: wp.array
    obs_radius: wp.array
    obs_count: wp.array
    sdf: wp.array
    raster_id: wp.array
    raster_origin: wp.array
    raster_res: wp.array

    @classmethod
    def build(cls, model: RingModel, circles: list, rasters: list | None = None, raster_ids=None) -> "RingWorld":
        """``circles[b]`` is an (n_b, 3) array of (cx, cy, r); ``rasters`` a list of
        ``(sdf[H, W], origin(x0, y0), resolution)`` and ``raster_ids[b]`` an index or -1."""
        batch = len(circles)
        circles = [np.asarray(c, dtype=np.float64).reshape(-1, 3) for c in circles]
        n_max = max([1] + [len(c) for c in circles])
        centers = np.zeros((batch, n_max, 2))
        radii = np.ones((batch, n_max))
        counts = np.zeros(batch, dtype=np.int32)
        for b, c in enumerate(circles):
            counts[b] = len(c)
            centers[b, : len(c)] = c[:, :2]
            radii[b, : len(c)] = c[:, 2]
        rasters = rasters or []
        if rasters:
            h = max(r[0].shape[0] for r in rasters)
            w = max(r[0].shape[1] for r in rasters)
            stack = np.zeros((len(rasters), h, w))
            for i, (sdf, _, _) in enumerate(rasters):
                stack[i] = np.pad(sdf, ((0, h - sdf.shape[0]), (0, w - sdf.shape[1])), mode="edge")
            origins = np.array([r[1] for r in rasters], dtype=np.float64).reshape(-1, 2)
            res = np.array([r[2] for r in rasters], dtype=np.float64)
        else:
            stack, origins, res = np.ones((1, 2, 2)), np.zeros((1, 2)), np.ones(1)
        ids = np.full(batch, -1, dtype=np.int32) if raster_ids is None else np.asarray(raster_ids, dtype=np.int32)
        T, V = model.dtype, model.vec
        return cls(
            wp.array(centers, dtype=V), wp.array(radii, dtype=T), wp.array(counts, dtype=wp.int32),
            wp.array(stack, dtype=T), wp.array(ids, dtype=wp.int32), wp.array(origins, dtype=V),
            wp.array(res, dtype=T),
        )

    @property
    def batch(self) -> int:
        return self.obs_count.shape[0]

    @property
    def n_max(self) -> int:
        return self.obs_center.shape[1]

    @functools.cached_property
    def struct(self):
        """This world as the kernels' ``World`` struct (the same arrays)."""
        return wt.make_struct(wt.WORLD, self)

    @property
    def kernel_args(self) -> dict:
        return {"world": self.struct}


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


class RingRollout:
    """A T-step rollout of B rings with one preallocated state (and scratch) per step.

    ``run()`` records on ``self.tape`` when ``requires_grad``; gradients of any loss of
    ``self.states`` with respect to the initial state and the controls follow from
    ``self.tape.backward``. The step launches and their adjoints are prepared once
    (``record_cmd``): a run replays the forward ones and puts each adjoint on the tape as a
    backward function (``Tape.record_func``), so neither direction packs arguments again. As for
    :class:`RingSimulator`, change controls, world and initial state in place (``assign``), never
    by rebinding their arrays.
    """

    def __init__(self, model: RingModel, world: RingWorld, controls: RingControls, horizon: int,
                 requires_grad: bool = False, impulses=None):
        """``impulses``: optional (T, B, 2) momentum impulses on the centres, one per step (fixed
        data, e.g. the teacher's draw of velocity kicks; not differentiated); none if None."""
        if horizon < 1:
            raise GrlsnamInputError("horizon", horizon, "must be >= 1")
        self.model, self.world, self.controls, self.horizon = model, world, controls, horizon
        self.requires_grad = requires_grad
        b = world.batch
        self.states = [RingState.zeros(model, b, requires_grad) for _ in range(horizon + 1)]
        self.scratch = [StepScratch.zeros(model, b, requires_grad) for _ in range(horizon)]
        self.numerical = wp.zeros(b, dtype=wp.int32)
        per_step = [None] * horizon   # None: the model's shared zero impulse (_step_launches)
        if impulses is not None:
            impulses = np.asarray(impulses, dtype=np.float64)
            if impulses.shape != (horizon, b, 2):
                raise GrlsnamInputError("impulses", impulses.shape, f"must have shape ({horizon}, {b}, 2)")
            per_step = [wp.array(v, dtype=model.vec) for v in impulses]
        self.tape = wp.Tape() if requires_grad else None
        # each launch prepared once, forward and (taped) adjoint; Warp's own Tape decides which
        # argument has which adjoint, as Tape.backward would
        helper = wp.Tape()
        self._launches = []
        for t in range(horizon):
            for args in _step_launches(model, world, self.states[t], controls, self.scratch[t], self.states[t + 1],
                                       self.numerical, per_step[t]):
                adj, grads = None, []
                if requires_grad and _has_adjoint(args):
                    adj = wp.launch(**args, adj_inputs=[helper.get_adjoint(a) for a in args["inputs"]],
                                    adj_outputs=[helper.get_adjoint(a) for a in args["outputs"]],
                                    adjoint=True, record_cmd=True)
                    grads = [a for v in args["inputs"] + args["outputs"] for a in wt.struct_arrays(v) if a.grad]
                self._launches.append((wp.launch(**args, record_cmd=True), adj, grads))

    @property
    def initial(self) -> RingState:
        return self.states[0]

    def run(self):
        for s in self.scratch:
            s.zero()  # the states need no zeroing: every step writes all of its output state
        self.numerical.zero_()
        if self.tape is not None:
            self.tape.reset()
            with self.tape:
                self._steps()
        else:
            self._steps()
        return self.states

    def recorded(self, zero_first=()) -> RecordedTape:
        """The taped rollout as prepared launches (:class:`~grlsnam.physics.recorded_tape.RecordedTape`),
        after one ``run()`` and whatever the caller recorded on ``self.tape`` (a loss, say; pass the
        arrays it accumulates into as ``zero_first``). Its ``forward()`` is ``run()`` again."""
        if self.tape is None:
            raise GrlsnamInputError("requires_grad", False, "only a taped rollout can be recorded")
        acc = [a for s in self.scratch for a in s.accumulated] + [self.numerical]
        return RecordedTape(self.tape, zero_first=acc + list(zero_first), forward_first=[f for f, _, _ in self._launches])

    def run_with_tracking_loss(self, ref: wp.array, loss: wp.array, weight: float = 1.0):
        """``run()``, then the state-tracking loss of every step's state (``launch_tracking_loss``)
        into ``loss`` (zeroed first), on the tape when the rollout has one."""
        loss.zero_()
        self.run()
        with self.tape if self.tape is not None else contextlib.nullcontext():
            launch_tracking_loss(self.model, self.states[1:], ref, loss, weight)

    def _steps(self):
        for fwd, adj, grads in self._launches:
            fwd.launch()
            if self.tape is not None and adj is not None:
                self.tape.record_func(adj.launch, grads)  # Tape.backward calls it, Tape.zero zeroes grads


class RingSimulator:
    """Forward-only stepping (no tape) for long runs: two states in turn, one scratch, and the
    launches of both directions recorded once (``record_cmd``) so a step costs little Python.

    The recorded launches hold the array pointers: change controls and world in place
    (``assign``), never by rebinding their arrays.
    """

    def __init__(self, model: RingModel, world: RingWorld, controls: RingControls):
        self.model, self.world, self.controls = model, world, controls
        self._states = [RingState.zeros(model, world.batch), RingState.zeros(model, world.batch)]
        self._current = 0
        self.scratch = StepScratch.zeros(model, world.batch)
        self.numerical = wp.zeros(world.batch, dtype=wp.int32)
        self._cmds = []
        for src, dst in ((0, 1), (1, 0)):
            a, b = self._states[src], self._states[dst]
            self._cmds.append([wp.launch(**args, record_cmd=True) for args in
                               _step_launches(model, world, a, controls, self.scratch, b, self.numerical)])

    @property
    def state(self) -> RingState:
        return self._states[self._current]

    @property
    def previous(self) -> RingState:
        """The state the last step started from (its forces are in ``scratch``)."""
        return self._states[1 - self._current]

    @property
    def buffers(self) -> tuple:
        """The two states ``state`` and ``previous`` alternate between (for queries prepared on them)."""
        return tuple(self._states)

    def step(self, n: int = 1) -> RingState:
        for _ in range(n):
            self.scratch.zero()
            for cmd in self._cmds[self._current]:
                cmd.launch()
            self._current = 1 - self._current
        return self.state


# ----------------------------------------------------------------------------- numpy API
def write(arr: wp.array, values):
    """Write numpy ``values`` into ``arr`` in place, cast to its dtype: on the CPU through the
    array's own numpy view (no staging array, a fifth of ``assign``'s cost), elsewhere ``assign``.
    The same values either way."""
    if arr.device.is_cpu:
        view, v = arr.numpy(), np.asarray(values)
        view[...] = v.reshape(view.shape) if v.size == view.size else v   # else numpy broadcasts (a scalar)
    else:
        arr.assign(values)


def _single_state(model: RingModel, center, theta, scale, shape_offsets, requires_grad=False) -> RingState:
    st = RingState.zeros(model, 1, requires_grad)
    st.assign(center=np.asarray(center, dtype=np.float64).reshape(1, 2), theta=[theta], scale=[scale])
    if shape_offsets is not None:
        psi = np.asarray(shape_offsets, dtype=np.float64)
        if psi.shape != (model.params.n_ctrl, 2):
            raise GrlsnamInputError("shape_offsets", psi.shape, f"must have shape ({model.params.n_ctrl}, 2)")
        st.assign(psi=psi.reshape(1, -1, 2))
    return st


def ipc_barrier(d, dhat: float = 0.5, barrier_dc: float = 0.01):
    """b(d) and b'(d) of eq. 39 (with the C2 continuation below d_c = barrier_dc * dhat), float64."""
    d = np.asarray(d, dtype=np.float64)
    flat = wp.array(d.ravel(), dtype=wp.float64)
    e = wp.zeros_like(flat)
    g = wp.zeros_like(flat)
    wp.launch(ipc_barrier_kernel, dim=flat.shape[0], inputs=[flat, wp.float64(dhat), wp.float64(barrier_dc * dhat)],
              outputs=[e, g])
    return e.numpy().reshape(d.shape), g.numpy().reshape(d.shape)


def ring_samples(center, theta: float, scale: float, shape_offsets=None, n_ctrl: int = 20, K: int = 64,
                 rest_radius: float = 0.35) -> np.ndarray:
    """World positions X_j (K, 2) of one ring (eq. 36 with shape offsets psi)."""
    model = cached_model(RingParams(n_ctrl=n_ctrl, n_samples=K, rest_radius=rest_radius), "float64")
    st = _single_state(model, center, theta, scale, shape_offsets)
    pts = wp.zeros((1, K), dtype=model.vec)
    tan = wp.zeros((1, K), dtype=model.vec)
    wp.launch(model.kernels.geometry, dim=(1, K), inputs=[model.geom, st.q], outputs=[pts, tan])
    return pts.numpy()[0]


def batch_ring_samples(model: RingModel, state: RingState) -> np.ndarray:
    """World samples (B, K, 2) of a batched state."""
    b, k = state.center.shape[0], model.params.n_samples
    pts = wp.zeros((b, k), dtype=model.vec)
    tan = wp.zeros((b, k), dtype=model.vec)
    wp.launch(model.kernels.geometry, dim=(b, k), inputs=[model.geom, state.q], outputs=[pts, tan])
    return pts.numpy()


def _clearance_launch(model: RingModel, world: RingWorld, state: RingState, out: wp.array | None, cap: float) -> dict:
    out = wp.zeros(world.batch, dtype=model.dtype) if out is None else out
    return dict(kernel=model.kernels.clearance, dim=world.batch,
                inputs=[model.geom, state.q, world.struct, model.dtype(cap)], outputs=[out])


def _goal_force_launch(model: RingModel, state: RingState, controls: RingControls, out: wp.array | None) -> dict:
    out = wp.zeros(state.center.shape[0], dtype=model.vec) if out is None else out
    return dict(kernel=model.kernels.goal_force, dim=state.center.shape[0],
                inputs=[model.model, state.q, controls.ctl], outputs=[out])


def _as_float64(a: np.ndarray) -> np.ndarray:
    return a.astype(np.float64)


def min_clearance(model: RingModel, world: RingWorld, state: RingState, cap: float = 1e3,
                  out: wp.array | None = None) -> np.ndarray:
    """Hard minimum clearance min_jk d_jk (B,) of the ring samples (Algorithm 1 line 4);
    ``out`` may be a preallocated (B,) array to write into."""
    args = _clearance_launch(model, world, state, out, cap)
    wp.launch(**args)
    return args["outputs"][0].numpy()


def goal_force(model: RingModel, state: RingState, controls: RingControls, out: wp.array | None = None) -> np.ndarray:
    """(B, 2) goal force of the centre form at ``state`` with the controls' goal and beta,
    -beta dE_goal/dc: the generalized force kernel's own term (the same Huber rule). ``out``: a
    (B,) vec array to reuse."""
    args = _goal_force_launch(model, state, controls, out)
    wp.launch(**args)
    return _as_float64(args["outputs"][0].numpy())


class PreparedQuery:
    """A query launch prepared once (``record_cmd``) over arrays that stay bound, replayed on each
    call: the same kernel on the same arrays as the plain function, without packing its arguments
    again (6 µs a call against 16 µs for the plain launch at B = 1 on the project's CPU machine).
    The navigator's double-buffered states and a policy's rollout states never rebind their
    arrays, so one query per (world, state) pair serves a whole run. Calling it returns the output
    as the plain function does (a view of its output array, overwritten by the next call)."""

    def __init__(self, launch: dict, convert=None):
        self._cmd = wp.launch(**launch, record_cmd=True)
        self._out = launch["outputs"][0]
        self._convert = convert

    def __call__(self) -> np.ndarray:
        self._cmd.launch()
        out = self._out.numpy()
        return out if self._convert is None else self._convert(out)

    @classmethod
    def min_clearance(cls, model: RingModel, world: RingWorld, state: RingState, *, cap: float = 1e3,
                      out: wp.array | None = None) -> "PreparedQuery":
        """:func:`min_clearance` of ``state`` on ``world``, prepared."""
        return cls(_clearance_launch(model, world, state, out, cap))

    @classmethod
    def goal_force(cls, model: RingModel, state: RingState, controls: RingControls, *,
                   out: wp.array | None = None) -> "PreparedQuery":
        """:func:`goal_force` of ``state`` under ``controls``, prepared."""
        return cls(_goal_force_launch(model, state, controls, out), convert=_as_float64)


def energies(model: RingModel, world: RingWorld, state: RingState, controls: RingControls,
             scratch: StepScratch | None = None, out: wp.array | None = None) -> dict:
    """Energy report of a batched state as a dict of (B,) numpy arrays (names in ENERGY_FIELDS);
    ``scratch`` and a (B, N_ENERGY) ``out`` may be buffers to reuse (a loop that reports often)."""
    if scratch is None:
        scratch = StepScratch.zeros(model, world.batch)
    else:
        scratch.zero()
    out = wp.zeros((world.batch, wt.N_ENERGY), dtype=model.dtype) if out is None else out
    launch_energy(model, world, state, controls, scratch, out)
    e = out.numpy()
    return {name: e[:, i].copy() for i, name in enumerate(wt.ENERGY_FIELDS)}


def raster_sdf_at(sdf: np.ndarray, origin, resolution: float, points) -> tuple[np.ndarray, np.ndarray]:
    """Bilinear raster SDF and its gradient at points (M, 2), exactly as the kernels see it."""
    pts = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    grid = wp.array(np.asarray(sdf, dtype=np.float64)[None], dtype=wp.float64)
    p = wp.array(pts, dtype=wp.vec2d)
    d = wp.zeros(len(pts), dtype=wp.float64)
    g = wp.zeros(len(pts), dtype=wp.vec2d)
    wp.launch(raster_distance_kernel, dim=len(pts),
              inputs=[grid, 0, wp.vec2d(*np.asarray(origin, dtype=np.float64)), wp.float64(resolution), p],
              outputs=[d, g])
    return d.numpy(), g.numpy()
