"""Ray, the optional backend for runs beyond one machine (``pip install 'grlsnam[distributed]'``):
the evaluation runner and the deep-RL sweep dispatch their tasks through a session opened here
(docs/scaling.md)."""

from __future__ import annotations

from .errors import GrlsnamInputError


def ray_module():
    """Ray, or a one-line input error saying how to install it."""
    try:
        import ray
    except ImportError:
        raise GrlsnamInputError("--backend", "ray", "Ray is not installed: pip install 'grlsnam[distributed]' "
                                                    "(or pip install ray)") from None
    return ray


def ray_session(address: str | None, cpus: int):
    """Join the cluster at ``address``, or start a local instance with ``cpus`` CPUs (no dashboard,
    worker logs not echoed); returns (ray, started_here) - who starts it shuts it down."""
    ray = ray_module()
    if ray.is_initialized():
        return ray, False
    kw = dict(include_dashboard=False, log_to_driver=False, configure_logging=False)
    if address:
        ray.init(address=address, **kw)
    else:
        ray.init(num_cpus=cpus, **kw)
    return ray, True
