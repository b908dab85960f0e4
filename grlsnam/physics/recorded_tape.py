"""A ``wp.Tape`` replayed from launches recorded once, forward and adjoint (``record_cmd``).

For fixed-shape loops (training a policy on rollouts of one size, benchmarks) most of a taped
step's cost on the CPU at small batch is Python: every launch packs its arguments again, and
``Tape.backward`` looks up every adjoint again. :class:`RecordedTape` does both once, from a tape
that has been run once, and keeps the packed launches; replaying them computes the same values
and gradients in the same order (the arrays are the same). It plays the role that a captured
graph (``wp.ScopedCapture``) plays on CUDA, with the same rule: write new inputs into the recorded
arrays (``assign``), never rebind them.
"""

from __future__ import annotations

import warp as wp

from ..errors import GrlsnamInputError


def _launch_kwargs(launch) -> dict:
    kernel, dim, max_blocks, inputs, outputs, device, block_dim = launch[:7]
    return dict(kernel=kernel, dim=dim, max_blocks=max_blocks, inputs=inputs, outputs=outputs, device=device,
                block_dim=block_dim)


class RecordedTape:
    """Forward and backward of a recorded tape as prepared launches.

    ``zero_first``: arrays that the forward accumulates into (atomic sums), zeroed before each
    forward replay, as the code that recorded the tape did before its own run.
    ``forward_first``: prepared forward launches of the entries that sit on the tape as backward
    functions (``Tape.record_func``, whose backward is replayed as it is); they run first.
    """

    def __init__(self, tape: wp.Tape, zero_first=(), forward_first=()):
        if not tape.launches:
            raise GrlsnamInputError("tape", "empty", "record the tape by running it once first")
        kernels = [launch for launch in tape.launches if not callable(launch)]
        n_funcs = len(tape.launches) - len(kernels)
        if any(callable(launch) for launch in tape.launches[n_funcs:]) or (n_funcs and not forward_first):
            raise GrlsnamInputError("tape", "record_func", "backward functions must come first and bring "
                                    "their forward launches (forward_first)")
        self.zero_first = list(zero_first)
        self._forward = list(forward_first) + [wp.launch(**_launch_kwargs(launch), record_cmd=True) for launch in kernels]
        self._adjoint = []
        for launch in reversed(tape.launches):
            if callable(launch):
                self._adjoint.append(launch)
                continue
            kw = _launch_kwargs(launch)
            cmd = wp.launch(**kw, adj_inputs=[tape.get_adjoint(a) for a in kw["inputs"]],
                            adj_outputs=[tape.get_adjoint(a) for a in kw["outputs"]], adjoint=True, record_cmd=True)
            self._adjoint.append(cmd.launch)
        # as Tape.zero() uses it; a struct argument's entry mirrors arrays that are entries of their own
        self._grads = [g for g in tape.gradients.values() if isinstance(g, wp.array)]

    def forward(self):
        for a in self.zero_first:
            a.zero_()
        for cmd in self._forward:
            cmd.launch()

    def zero(self):
        """Zero every gradient the backward pass accumulates into (``Tape.zero``)."""
        for g in self._grads:
            g.zero_()

    def backward(self, loss: wp.array):
        """Reverse pass seeded with d loss = 1 (``Tape.backward(loss=...)``)."""
        loss.grad.fill_(1.0)
        for launch in self._adjoint:
            launch()
