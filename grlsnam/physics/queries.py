"""Queries of the ring model returning numpy (paper eqs. 36, 39, 45 and Algorithm 1 line 4): the
barrier b(d), b'(d), the ring's samples X_j, the hard minimum clearance, the goal force, the
energy report and the raster SDF, plus :class:`PreparedQuery` (a query launch recorded once)."""

from __future__ import annotations

import numpy as np
import warp as wp

from warp_kernels import types as wt
from warp_kernels.distance import raster_distance_kernel
from warp_kernels.ipc_barrier import ipc_barrier_kernel

from ..errors import GrlsnamInputError
from ..robot import RingParams
from .controls import RingControls
from .model import RingModel, cached_model
from .state import RingState
from .step import StepScratch, launch_energy
from .world import RingWorld


def _single_state(model: RingModel, center, theta, scale, shape_offsets, requires_grad=False) -> RingState:
    st = RingState.zeros(model, 1, requires_grad)
    st.assign(center=np.asarray(center, dtype=np.float64).reshape(1, 2), theta=[theta], scale=[scale])
    if shape_offsets is not None:
        psi = np.asarray(shape_offsets, dtype=np.float64)
        if psi.shape != (model.params.n_ctrl, 2):
            raise GrlsnamInputError("shape_offsets", psi.shape, f"must have shape ({model.params.n_ctrl}, 2)")
        st.assign(psi=psi.reshape(1, -1, 2))
    return st


def ipc_barrier(d, dhat: float = RingParams.dhat, barrier_dc: float = RingParams.barrier_dc):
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

    def launch(self):
        """Run the query into its output array, reading nothing back (e.g. inside a graph capture)."""
        self._cmd.launch()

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
