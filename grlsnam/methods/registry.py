"""The one place methods are registered, in the order the command line and the reports list them.

Built-in methods are registered on first use (:mod:`.builtin`). A method of your own is one module
that calls :func:`register` with a :class:`~grlsnam.methods.base.Method` object; name the module in
the environment variable ``GRLSNAM_METHODS`` (comma-separated module names, imported by every
process of a run, pool workers included) or in the ``grlsnam.methods`` entry-point group of your
package (docs/architecture.md, "Adding a method")."""

from __future__ import annotations

import importlib
import os
from importlib.metadata import entry_points

from ..errors import GrlsnamInputError
from .base import Method

PLUGINS_ENV = "GRLSNAM_METHODS"
ENTRY_POINT_GROUP = "grlsnam.methods"
_REGISTRY: dict[str, Method] = {}
_loaded = False


def register(method: Method) -> Method:
    """Add ``method`` under its name (a second registration of one name is refused)."""
    if not isinstance(method, Method) or not method.name:
        raise GrlsnamInputError("method", method, "must be a grlsnam.methods.Method with a name")
    if method.name in _REGISTRY and _REGISTRY[method.name] is not method:
        raise GrlsnamInputError("method", method.name, "is registered already")
    _REGISTRY[method.name] = method
    return method


def _load():
    global _loaded
    if _loaded:
        return
    _loaded = True
    from . import builtin  # noqa: F401  (registers the built-in methods)

    for name in filter(None, (s.strip() for s in os.environ.get(PLUGINS_ENV, "").split(","))):
        try:
            importlib.import_module(name)
        except ImportError as exc:
            raise GrlsnamInputError(PLUGINS_ENV, name, f"cannot import the method module: {exc}") from None
    for ep in entry_points(group=ENTRY_POINT_GROUP):
        ep.load()


def names() -> tuple:
    """Every registered method's name, in registration order."""
    _load()
    return tuple(_REGISTRY)


def get(name: str, field: str = "--method") -> Method:
    """The method called ``name``; an unknown name is a one-line error naming ``field``."""
    _load()
    if name not in _REGISTRY:
        raise GrlsnamInputError(field, name, f"unknown method; choose from {list(_REGISTRY)}")
    return _REGISTRY[name]


def find(name: str) -> Method | None:
    """The method called ``name``, or None (a report reading records of a method not registered here)."""
    _load()
    return _REGISTRY.get(name)
