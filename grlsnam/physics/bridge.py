"""Torch <-> Warp bridge: a ``torch.autograd.Function`` whose forward is the Warp ring rollout
and whose backward is that rollout's ``wp.Tape`` (DESIGN.md, PyTorch interoperability).

The physics exists once, in Warp; torch only sees the trajectory and its vector-Jacobian
products. Each forward records a fresh rollout (its own per-step arrays and tape), so
``backward`` may be called several times on one forward (``torch.autograd.gradcheck`` does).
"""

from __future__ import annotations

import numpy as np
import torch
import warp as wp

from .. import physics as ph
from ..errors import GrlsnamInputError
from ..robot import STATE_FIELDS

TORCH_DTYPES = {wp.float32: torch.float32, wp.float64: torch.float64}
STATE_INPUTS = STATE_FIELDS   # the bridge's state inputs are the physics state, in its order
CONTROL_INPUTS = ("beta", "lam", "alpha", "mu", "port")
OUTPUTS = ("center", "theta", "scale", "psi", "p_center")
# per step t < T: the soft-clearance sum S_t of state t (d_soft = -ln(S)/kappa, Appendix C.2)
STEP_OUTPUTS = ("soft_sum",)


class RolloutEngine:
    """Fixed model, world, goal and horizon; differentiable in the initial state and the controls."""

    def __init__(self, model: ph.RingModel, world: ph.RingWorld, goal, horizon: int, alpha_raster: float = 1.5,
                 impulses=None):
        """``impulses``: optional (T, B, 2) momentum impulses on the centres, one per step (fixed
        data, e.g. a draw of velocity kicks; not differentiated)."""
        self.model, self.world, self.horizon = model, world, horizon
        self.goal = np.broadcast_to(np.asarray(goal, dtype=np.float64), (world.batch, 2)).copy()
        self.alpha_raster = alpha_raster
        self.torch_dtype = TORCH_DTYPES[model.dtype]
        self.impulses = impulses   # RingRollout checks the shape

    def new_rollout(self) -> ph.RingRollout:
        ctrl = ph.RingControls.constant(self.model, self.world.batch, self.world.n_max, goal=self.goal,
                                        requires_grad=True)
        ctrl.alpha_raster.assign(np.full(self.world.batch, self.alpha_raster))
        return ph.RingRollout(self.model, self.world, ctrl, self.horizon, requires_grad=True, impulses=self.impulses)


def _to_np(t: torch.Tensor) -> np.ndarray:
    return t.detach().cpu().numpy()


class WarpRollout(torch.autograd.Function):
    """(engine, *initial state, *controls) -> (center, theta, scale, psi, p_center) over T+1 steps,
    and the per-step soft-clearance sums (T steps)."""

    @staticmethod
    def forward(ctx, engine: RolloutEngine, *tensors):
        n_state = len(STATE_INPUTS)
        states, controls = tensors[:n_state], tensors[n_state:]
        for t in tensors:
            if t.dtype != engine.torch_dtype:
                raise GrlsnamInputError("dtype", str(t.dtype), f"bridge expects {engine.torch_dtype}")
        roll = engine.new_rollout()
        roll.initial.assign(**{k: _to_np(v) for k, v in zip(STATE_INPUTS, states)})
        for name, value in zip(CONTROL_INPUTS, controls):
            getattr(roll.controls, name).assign(_to_np(value))
        roll.run()
        ctx.roll = roll
        ctx.device = tensors[0].device
        outs = []
        for name in OUTPUTS:
            arr = np.stack([getattr(st, name).numpy() for st in roll.states])
            outs.append(torch.from_numpy(arr).to(dtype=engine.torch_dtype, device=ctx.device))
        for name in STEP_OUTPUTS:
            arr = np.stack([getattr(sc, name).numpy() for sc in roll.scratch])
            outs.append(torch.from_numpy(arr).to(dtype=engine.torch_dtype, device=ctx.device))
        return tuple(outs)

    @staticmethod
    def backward(ctx, *grads):
        roll: ph.RingRollout = ctx.roll
        roll.tape.zero()
        seeds, direct = {}, {}
        for name, g in zip(STEP_OUTPUTS, grads[len(OUTPUTS):]):
            if g is None:
                continue
            g = _to_np(g)
            for t, sc in enumerate(roll.scratch):
                arr = getattr(sc, name)
                seeds[arr] = wp.array(g[t], dtype=arr.dtype)
        for name, g in zip(OUTPUTS, grads[: len(OUTPUTS)]):
            if g is None:
                continue
            g = _to_np(g)
            # states[0] is no kernel's output: its direct gradient is added by hand below
            direct[name] = g[0]
            for t, st in enumerate(roll.states[1:], start=1):
                arr = getattr(st, name)
                seeds[arr] = wp.array(g[t], dtype=arr.dtype)
        roll.tape.backward(grads=seeds)
        out = [None]
        for name in STATE_INPUTS:
            g = getattr(roll.initial, name).grad.numpy().copy()
            if name in direct:
                g = g + direct[name]
            out.append(torch.from_numpy(g).to(dtype=TORCH_DTYPES[roll.model.dtype], device=ctx.device))
        for name in CONTROL_INPUTS:
            g = getattr(roll.controls, name).grad.numpy().copy()
            out.append(torch.from_numpy(g).to(dtype=TORCH_DTYPES[roll.model.dtype], device=ctx.device))
        roll.tape.zero()
        return tuple(out)


def warp_rollout(engine: RolloutEngine, initial: dict, controls: dict):
    """Functional form: ``initial`` maps STATE_INPUTS to tensors, ``controls`` maps CONTROL_INPUTS;
    returns a dict of trajectories (T+1, B, ...) keyed by OUTPUTS, and ``soft_sum`` (T, B)."""
    args = [initial[k] for k in STATE_INPUTS] + [controls[k] for k in CONTROL_INPUTS]
    return dict(zip(OUTPUTS + STEP_OUTPUTS, WarpRollout.apply(engine, *args)))
