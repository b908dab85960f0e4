"""The Warp device a run allocates its arrays and launches its kernels on (``--device``).

``select("cpu" | "cuda" | "cuda:N")`` makes it Warp's default device, so every ``wp.array`` and
launch of the physics, the navigator and the policies lands there (the torch side — meta-policy,
deep-RL policies — stays on the CPU). The choice is also put in the environment
(``GRLSNAM_DEVICE``), where the evaluation's worker processes read it. A machine without a CUDA
device refuses ``cuda`` with a one-line error.
"""

from __future__ import annotations

import os
import re

from .errors import GrlsnamInputError

ENV = "GRLSNAM_DEVICE"


def parse(name: str) -> tuple[str, int | None]:
    """("cpu", None) or ("cuda", N) from a device name; a one-line error for anything else."""
    m = re.fullmatch(r"(cpu|cuda)(?::(\d+))?", str(name).strip())
    if not m or (m.group(1) == "cpu" and m.group(2) is not None):
        raise GrlsnamInputError("--device", name, "must be cpu, cuda or cuda:N")
    return m.group(1), (int(m.group(2)) if m.group(2) is not None else (0 if m.group(1) == "cuda" else None))


def select(name: str | None) -> str:
    """Make ``name`` (default: $GRLSNAM_DEVICE, else the CPU) Warp's default device; returns it."""
    import warp_kernels  # noqa: F401  (initialises Warp quietly)
    import warp as wp

    name = name or os.environ.get(ENV) or "cpu"
    kind, index = parse(name)
    if kind == "cuda":
        n = wp.get_cuda_device_count()
        if n == 0:
            raise GrlsnamInputError("--device", name, "no CUDA device on this machine (Warp sees only the CPU)")
        if index >= n:
            raise GrlsnamInputError("--device", name, f"this machine has {n} CUDA device(s): cuda:0 to cuda:{n - 1}")
        name = f"cuda:{index}"
    wp.set_device(name)
    os.environ[ENV] = name
    return name
