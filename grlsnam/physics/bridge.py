"""Torch <-> Warp bridge: a ``torch.autograd.Function`` whose forward is the Warp ring rollout
and whose backward is that rollout's ``wp.Tape`` (docs/gradients.md, "The torch bridge").

The physics exists once, in Warp; torch only sees the trajectory and its vector-Jacobian
products. Each forward records a fresh rollout (its own per-step arrays and tape), so
``backward`` may be called several times on one forward (``torch.autograd.gradcheck`` does).

Every input and output, with its shape and dtype, is listed in docs/gradients.md (the table is
checked against :data:`INPUT_SHAPES` and :data:`OUTPUT_SHAPES`); :func:`warp_rollout` checks
its inputs against them before anything runs.
"""

from __future__ import annotations

import difflib
from collections.abc import Mapping

import numpy as np
import torch
import warp as wp

from .. import physics as ph
from ..errors import GrlsnamInputError
from ..robot import STATE_FIELDS

TORCH_DTYPES = {wp.float32: torch.float32, wp.float64: torch.float64}
STATE_INPUTS = STATE_FIELDS   # the bridge's state inputs are the physics state, in its order
CONTROL_INPUTS = ("beta", "lam", "alpha", "mu", "port", "goal")
# controls that warp_rollout may omit: then the engine's fixed goal (no gradient) is used
OPTIONAL_CONTROLS = ("goal",)
OUTPUTS = ("center", "theta", "scale", "psi", "p_center")
# per step t < T: the soft-clearance sum S_t of state t (d_soft = -ln(S)/kappa, Appendix C.2)
STEP_OUTPUTS = ("soft_sum",)

# Shapes in symbols: B robots (world.batch), n_ctrl shape control points (RingParams.n_ctrl),
# n_max obstacle slots per robot (world.n_max, at least 1), T steps (the engine's horizon).
INPUT_SHAPES = {
    "center": ("B", 2), "theta": ("B",), "scale": ("B",), "psi": ("B", "n_ctrl", 2),
    "p_center": ("B", 2), "p_theta": ("B",), "p_scale": ("B",), "p_psi": ("B", "n_ctrl", 2),
    "beta": ("B",), "lam": ("B",), "alpha": ("B", "n_max"), "mu": ("B",), "port": ("B", 2), "goal": ("B", 2),
}
OUTPUT_SHAPES = {**{name: ("T+1",) + INPUT_SHAPES[name] for name in OUTPUTS}, "soft_sum": ("T", "B")}


def format_shape(symbols) -> str:
    """``("B", "n_ctrl", 2)`` -> ``"(B, n_ctrl, 2)"`` (the docs' table writes shapes so)."""
    return "(" + ", ".join(str(s) for s in symbols) + ("," if len(symbols) == 1 else "") + ")"


class RolloutEngine:
    """Fixed model, world, horizon and default goal; differentiable in the initial state and the
    controls (the goal among them, when :func:`warp_rollout` is given one)."""

    def __init__(self, model: ph.RingModel, world: ph.RingWorld, goal, horizon: int, alpha_raster: float = 1.5,
                 impulses=None):
        """``goal``: the goal x_g, (2,) or (B, 2), used when the controls bring none.
        ``impulses``: optional (T, B, 2) momentum impulses on the centres, one per step (fixed
        data, e.g. a draw of velocity kicks; not differentiated)."""
        self.model, self.world, self.horizon = model, world, horizon
        self.goal = np.broadcast_to(np.asarray(goal, dtype=np.float64), (world.batch, 2)).copy()
        self.alpha_raster = alpha_raster
        self.torch_dtype = TORCH_DTYPES[model.dtype]
        self.impulses = impulses   # RingRollout checks the shape

    @property
    def dims(self) -> dict:
        """The value of each shape symbol of INPUT_SHAPES and OUTPUT_SHAPES for this engine."""
        b, t = self.world.batch, self.horizon
        return {"B": b, "n_ctrl": self.model.params.n_ctrl, "n_max": self.world.n_max, "T": t, "T+1": t + 1}

    def shape(self, name: str, output: bool = False) -> tuple:
        """The concrete shape of input ``name`` (of output ``name`` with ``output``)."""
        symbols = (OUTPUT_SHAPES if output else INPUT_SHAPES)[name]
        d = self.dims
        return tuple(d[s] if isinstance(s, str) else s for s in symbols)

    def new_rollout(self) -> ph.RingRollout:
        ctrl = ph.RingControls.constant(self.model, self.world.batch, self.world.n_max, goal=self.goal,
                                        requires_grad=True)
        ctrl.alpha_raster.assign(np.full(self.world.batch, self.alpha_raster))
        return ph.RingRollout(self.model, self.world, ctrl, self.horizon, requires_grad=True, impulses=self.impulses)


def _to_np(t: torch.Tensor) -> np.ndarray:
    return t.detach().cpu().numpy()


def _check_tensor(engine: RolloutEngine, field: str, name: str, value) -> None:
    want = engine.shape(name)
    shown = format_shape(INPUT_SHAPES[name])
    if not isinstance(value, torch.Tensor):
        raise GrlsnamInputError(field, type(value).__name__,
                                f"must be a torch.Tensor of shape {shown} = {want}, dtype {engine.torch_dtype}")
    if tuple(value.shape) != want:
        raise GrlsnamInputError(field, tuple(value.shape), f"must have shape {shown} = {want}")
    if value.dtype != engine.torch_dtype:
        raise GrlsnamInputError(field, str(value.dtype), f"must be {engine.torch_dtype} (the engine's model is "
                                f"{np.dtype(engine.model.np_dtype).name})")
    bad = int((~torch.isfinite(value.detach())).sum())
    if bad:
        raise GrlsnamInputError(field, f"{bad} of {value.numel()} entries NaN or infinite", "must be finite")


def _check_keys(where: str, given, names, optional=(), elsewhere=(), other="") -> None:
    if not isinstance(given, Mapping):
        raise GrlsnamInputError(where, type(given).__name__, f"must be a dict with keys {list(names)}")
    for key in given:
        if key not in names:
            field = f"{where}[{key!r}]"
            if key in elsewhere:
                raise GrlsnamInputError(field, key, f"belongs in {other}, not {where} ({where} takes {list(names)})")
            close = difflib.get_close_matches(str(key), list(names), n=1, cutoff=0.5)
            hint = f"did you mean {close[0]!r}? " if close else ""
            raise GrlsnamInputError(field, key, f"unknown key; {hint}expected {list(names)}")
    missing = [k for k in names if k not in given and k not in optional]
    if missing:
        raise GrlsnamInputError(f"{where}[{missing[0]!r}]", None, f"missing; expected keys {list(names)}"
                                + (f" ({', '.join(optional)} optional)" if optional else ""))


def check_inputs(engine: RolloutEngine, initial, controls) -> None:
    """Refuse, before anything runs, inputs that do not match INPUT_SHAPES: a missing or unknown
    key (with the close name), a non-tensor, a wrong shape or dtype, a non-finite value. The
    one-line error names the entry, e.g. ``initial['psi']``, and the expected shape."""
    _check_keys("initial", initial, STATE_INPUTS, elsewhere=CONTROL_INPUTS, other="controls")
    _check_keys("controls", controls, CONTROL_INPUTS, optional=OPTIONAL_CONTROLS, elsewhere=STATE_INPUTS,
                other="initial")
    for where, given, names in (("initial", initial, STATE_INPUTS), ("controls", controls, CONTROL_INPUTS)):
        for name in names:
            if name in given:
                _check_tensor(engine, f"{where}[{name!r}]", name, given[name])


def initial_from_state(state: ph.RingState, requires_grad: bool = False, device=None) -> dict:
    """The bridge's ``initial`` dict from a :class:`~grlsnam.physics.RingState`: one tensor per
    STATE_INPUTS entry, a copy of the state's values in its dtype (float64 for a float64 model),
    each a leaf with ``requires_grad`` as asked."""
    values = state.numpy()   # copies, keyed by STATE_FIELDS (STATE_INPUTS is that list); vec2 as (..., 2)
    return {name: (torch.from_numpy(values[name]) if device is None else torch.from_numpy(values[name]).to(device))
            .requires_grad_(requires_grad) for name in STATE_INPUTS}


class WarpRollout(torch.autograd.Function):
    """(engine, *initial state, *controls) -> (center, theta, scale, psi, p_center) over T+1 steps,
    and the per-step soft-clearance sums (T steps); the tensors in the order STATE_INPUTS,
    CONTROL_INPUTS (all of them, the goal included). :func:`warp_rollout` is the checked,
    dict-based form."""

    @staticmethod
    def forward(ctx, engine: RolloutEngine, *tensors):
        names = STATE_INPUTS + CONTROL_INPUTS
        if len(tensors) != len(names):
            raise GrlsnamInputError("WarpRollout.apply", len(tensors),
                                    f"takes {len(names)} tensors after the engine, in the order {list(names)}")
        for name, t in zip(names, tensors):
            _check_tensor(engine, name, name, t)
        n_state = len(STATE_INPUTS)
        states, controls = tensors[:n_state], tensors[n_state:]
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


def warp_rollout(engine: RolloutEngine, initial: dict, controls: dict) -> dict:
    """The T-step Warp rollout as a differentiable torch function.

    ``initial`` maps every STATE_INPUTS name to a tensor, ``controls`` every CONTROL_INPUTS name
    (``goal`` optional: the engine's goal, not differentiated, when absent); shapes as in
    INPUT_SHAPES (``engine.shape(name)``), dtype ``engine.torch_dtype``. Both are checked first
    (:func:`check_inputs`). Returns a dict: each OUTPUTS trajectory (T+1, B, ...) and ``soft_sum``
    (T, B), in the engine's dtype; gradients flow back to every input that requires them."""
    check_inputs(engine, initial, controls)
    if "goal" not in controls:
        ref = controls["beta"]
        controls = {**controls, "goal": torch.as_tensor(engine.goal, dtype=engine.torch_dtype, device=ref.device)}
    args = [initial[k] for k in STATE_INPUTS] + [controls[k] for k in CONTROL_INPUTS]
    return dict(zip(OUTPUTS + STEP_OUTPUTS, WarpRollout.apply(engine, *args)))
