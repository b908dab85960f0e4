"""Warp kernels for the hyperelastic ring (paper Appendix C, D.3).

Kernels only: no orchestration. Every kernel is generic over the scalar type and is
instantiated for float32 and float64 at import time (see :mod:`warp_kernels.types`).
"""

import os
import sys
import tempfile

import warp as wp

wp.config.log_level = 40  # keep Warp's start-up chatter out of CLI output

_NO_DRIVER = "Could not find or load the NVIDIA CUDA driver"


def _init_quietly():
    """``wp.init()`` with the native 'no CUDA driver' notice filtered out of stderr (CPU machines
    print it on every start); any other native message is passed on."""
    try:
        fd = sys.stderr.fileno()
    except (AttributeError, OSError, ValueError):
        wp.init()
        return
    sys.stderr.flush()
    saved = os.dup(fd)
    with tempfile.TemporaryFile(mode="w+b") as tmp:
        os.dup2(tmp.fileno(), fd)
        try:
            wp.init()
        finally:
            os.dup2(saved, fd)
            os.close(saved)
        tmp.seek(0)
        text = tmp.read().decode(errors="replace")
    rest = "".join(line for line in text.splitlines(keepends=True) if _NO_DRIVER not in line)
    if rest:
        sys.stderr.write(rest)


_init_quietly()
