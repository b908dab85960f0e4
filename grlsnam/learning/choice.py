"""How a meta-policy is named wherever one is chosen (``navigate --meta-policy``, ``eval
--meta-policy``, a suite's ``"meta_policy"``): ``constant`` (the E.2 coefficients, the default),
``learned`` (the shipped checkpoint), ``best-constant`` (the shipped best-constant reference: the
context-free coefficients that the same optimiser found on the same training windows and
objective, issue 27) or the path of a checkpoint file (a training run's ``meta_policy.pt``); one
resolver, so every place accepts the same names with the same errors."""

from __future__ import annotations

from pathlib import Path

from ..errors import GrlsnamInputError
from ..jsonio import resolve_path

NAMES = ("constant", "learned", "best-constant")


def meta_policy_path(value, field: str, base: Path | None = None) -> Path | None:
    """None for ``constant``; the shipped checkpoints for ``learned`` and ``best-constant``; else ``value`` as a checkpoint
    path (relative to ``base``, a suite's folder, when given), loaded once so that a bad file is
    refused now (a one-line error naming ``field``), not in every episode."""
    from .meta_policy_net import best_constant_checkpoint, default_checkpoint, load_checkpoint

    if value == "constant":
        return None
    if not isinstance(value, str) or not value:
        raise GrlsnamInputError(field, value, f"must be {' or '.join(repr(n) for n in NAMES)} or a checkpoint path")
    shipped = {"learned": default_checkpoint, "best-constant": best_constant_checkpoint}
    p = shipped[value]() if value in shipped else resolve_path(value, base)
    if not p.is_file():
        what = "the shipped checkpoint is missing" if value in shipped else \
            f"neither {', '.join(repr(n) for n in NAMES)} nor an existing checkpoint file"
        raise GrlsnamInputError(field, value, what)
    try:
        load_checkpoint(p)
    except GrlsnamInputError as exc:
        raise GrlsnamInputError(field, value, f"{exc.field}: {exc.reason}") from None
    return p


def load_meta_policy(path: Path | str | None):
    """The navigator's meta-policy for a resolved :func:`meta_policy_path` (None: the constant one)."""
    from ..navigation.meta_policy import ConstantMetaPolicy

    if path is None:
        return ConstantMetaPolicy()
    from .meta_policy_net import LearnedMetaPolicy, load_checkpoint

    net, _ = load_checkpoint(path)
    return LearnedMetaPolicy(net, name=Path(path).stem)
