"""Ray, the optional backend for runs beyond one machine (``pip install 'grlsnam[distributed]'``):
the evaluation runner and the deep-RL sweep dispatch their tasks through a session opened here
(docs/scaling.md)."""

from __future__ import annotations

from .errors import GrlsnamInputError


def pool_worker_init(parent: int, on_sigterm=None):
    """Initializer of every process pool's workers (evaluation, Table 5, deep-RL sweeps): Ctrl-C is
    the parent's to handle (no tracebacks from every worker), and a worker whose parent died
    (SIGKILL) exits instead of computing on as an orphan. ``on_sigterm``: the worker's SIGTERM
    handler, the parent's way of stopping a task that must save its work first."""
    import os
    import signal
    import threading
    import time

    signal.signal(signal.SIGINT, signal.SIG_IGN)
    if on_sigterm is not None:
        signal.signal(signal.SIGTERM, on_sigterm)

    def watch():
        while True:
            if os.getppid() != parent:
                os._exit(1)
            time.sleep(0.5)

    threading.Thread(target=watch, daemon=True).start()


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
        try:
            ray.init(address=address, **kw)
        except (ConnectionError, ValueError, RuntimeError, TimeoutError) as exc:
            first = (str(exc).strip().splitlines() or [type(exc).__name__])[0]
            raise GrlsnamInputError("--address", address, f"Ray could not join that cluster: {first}") from None
    else:
        ray.init(num_cpus=cpus, **kw)
    return ray, True


ADDRESS_FORMS = "auto, HOST:PORT (the head's GCS port, e.g. head:6379) or ray://HOST:PORT (Ray Client)"


def check_address(address: str, probe_s: float = 5.0) -> None:
    """A Ray address to join, checked before any work: one of ADDRESS_FORMS, Ray Client's package
    for ``ray://``, and something answering at HOST:PORT within ``probe_s`` (Ray itself retries
    an unreachable head for minutes)."""
    import importlib.util
    import socket

    if address == "auto":   # Ray finds the cluster this machine belongs to
        return
    client = address.startswith("ray://")
    host, sep, port = address[len("ray://"):].rpartition(":") if client else address.rpartition(":")
    if not sep or not host or not port.isdigit() or not 0 < int(port) < 65536:
        raise GrlsnamInputError("--address", address, f"must be {ADDRESS_FORMS}")
    if ":" in host and not (host.startswith("[") and host.endswith("]")):
        raise GrlsnamInputError("--address", address, "an IPv6 host goes in brackets: [::1]:6379")
    if client and importlib.util.find_spec("grpc") is None:
        raise GrlsnamInputError("--address", address, "ray:// needs Ray Client: pip install 'ray[client]' (or give "
                                                      "the head's HOST:6379)")
    try:
        socket.create_connection((host.strip("[]"), int(port)), timeout=probe_s).close()   # [::1]: IPv6
    except OSError as exc:
        raise GrlsnamInputError("--address", address, f"nothing answers at {host}:{port} "
                                                      f"({type(exc).__name__}: {exc})") from None


def check_backend(backend: str, address: str | None = None) -> None:
    """Before any work: ``--address`` only with Ray, Ray installed when it is asked for, and an
    address that can be joined (:func:`check_address`)."""
    if address is not None and backend != "ray":
        raise GrlsnamInputError("--address", address, "needs --backend ray")
    if backend == "ray":
        ray_module()
        if address is not None:
            check_address(address)


def ray_tasks(fn, calls: list[tuple], on_done, cpus: int, address: str | None = None) -> None:
    """``fn(*args)`` for every ``args`` of ``calls`` as Ray tasks (one CPU each; a task whose worker
    dies is retried once), ``on_done(i, result, exc)`` as each finishes (``exc`` set when it failed
    for good). Ctrl-C, or an error in ``on_done``, cancels the tasks not yet finished."""
    ray, started = ray_session(address, cpus)
    remote = ray.remote(max_retries=1, num_cpus=1)(fn)
    refs = {remote.remote(*args): i for i, args in enumerate(calls)}
    pending = list(refs)
    try:
        while pending:
            ready, pending = ray.wait(pending, num_returns=1)
            for ref in ready:
                try:
                    result, exc = ray.get(ref), None
                except Exception as err:  # noqa: BLE001 - the worker died twice (or its node went away)
                    result, exc = None, err
                on_done(refs[ref], result, exc)
    except BaseException:
        for ref in pending:
            ray.cancel(ref, force=True)
        raise
    finally:
        if started:
            ray.shutdown()
