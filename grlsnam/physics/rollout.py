"""T-step rollouts of the ring dynamics (paper Algorithm 1 iterated; Sec. 3's differentiable
rollouts): :class:`RingRollout`, one preallocated state per step on a ``wp.Tape``, and
:class:`RingSimulator`, forward-only stepping between two states (docs/physics.md, "Rollouts and
the tape": a taped rollout never reuses a buffer)."""

from __future__ import annotations

import contextlib

import numpy as np
import warp as wp

from warp_kernels import types as wt

from ..errors import GrlsnamInputError
from .controls import RingControls
from .model import RingModel
from .recorded_tape import RecordedTape
from .state import RingState
from .step import StepScratch, _has_adjoint, _step_launches, launch_tracking_loss
from .world import RingWorld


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
                 requires_grad: bool = False, impulses=None, initial: RingState | None = None):
        """``impulses``: optional (T, B, 2) momentum impulses on the centres, one per step (fixed
        data, e.g. the teacher's draw of velocity kicks; not differentiated); none if None.
        ``initial``: a state to start from in place of the rollout's own (the rollout then reads
        that state's arrays, e.g. a simulator's buffer, without copying it in)."""
        if horizon < 1:
            raise GrlsnamInputError("horizon", horizon, "must be >= 1")
        self.model, self.world, self.controls, self.horizon = model, world, controls, horizon
        self.requires_grad = requires_grad
        b = world.batch
        self.states = [initial if initial is not None else RingState.zeros(model, b, requires_grad)] + [
            RingState.zeros(model, b, requires_grad) for _ in range(horizon)]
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
    def buffers(self) -> tuple:
        """The two states ``state`` and ``previous`` alternate between (for queries prepared on them)."""
        return tuple(self._states)

    def step(self, n: int = 1) -> RingState:
        for _ in range(n):
            self.replay(self._current)
            self.advance()
        return self.state

    def replay(self, parity: int):
        """The launches of one step from buffer ``parity`` into the other, without changing which
        buffer is current (for a caller that captures them in a graph: ``advance`` after each replay)."""
        self.scratch.zero()
        for cmd in self._cmds[parity]:
            cmd.launch()

    @property
    def parity(self) -> int:
        """Which of the two buffers holds the current state (0 or 1)."""
        return self._current

    def advance(self):
        """Make the other buffer current (what ``step`` does after its launches)."""
        self._current = 1 - self._current
