"""One time step of B rings (paper Sec. 3, Appendix C.1 eqs. 34-36): the configuration
q = (o, theta, s, psi) and its momenta p = (p_o, p_theta, p_s, p_psi) as Warp arrays, and
:func:`write`, the in-place copy of numpy values into any array the kernels hold."""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np
import warp as wp

from warp_kernels import types as wt

from ..robot import STATE_FIELDS
from .model import RingModel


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



def write(arr: wp.array, values):
    """Write numpy ``values`` into ``arr`` in place, cast to its dtype: on the CPU through the
    array's own numpy view (no staging array, a fifth of ``assign``'s cost), elsewhere ``assign``.
    The same values either way."""
    if arr.device.is_cpu:
        view, v = arr.numpy(), np.asarray(values)
        view[...] = v.reshape(view.shape) if v.size == view.size else v   # else numpy broadcasts (a scalar)
    else:
        arr.assign(values)


class HostMirror:
    """A Warp array and the numpy copy Python reads and writes between launches. On the CPU the
    copy is the array's own memory (``host`` is its numpy view: nothing is ever copied, and
    :meth:`pull` / :meth:`push` do nothing); on a GPU ``pull`` fetches the array and ``push`` sends
    the host copy back, so code that edits ``host`` at events runs unchanged on either device."""

    def __init__(self, arr: wp.array):
        self.dev = arr
        self.on_cpu = arr.device.is_cpu
        self.host = arr.numpy()   # on the CPU a view of the array; elsewhere a fresh host copy

    def pull(self):
        if not self.on_cpu:
            self.host[...] = self.dev.numpy()

    def push(self):
        if not self.on_cpu:
            self.dev.assign(self.host)

    @classmethod
    def of(cls, values, dtype) -> "HostMirror":
        return cls(wp.array(np.ascontiguousarray(values), dtype=dtype))
