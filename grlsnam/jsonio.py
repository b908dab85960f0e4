"""Strict JSON for every results file: no ``Infinity`` or ``NaN`` tokens (which jq, JavaScript and
pyarrow reject), a non-finite number is written as ``null``; and atomic writes."""

from __future__ import annotations

import json
import math
import os
from pathlib import Path

import numpy as np


def strict(obj):
    """A copy of ``obj`` with numpy scalars and arrays as plain Python values and every
    non-finite float as None."""
    if isinstance(obj, dict):
        return {str(k): strict(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [strict(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return strict(obj.tolist())
    if isinstance(obj, (bool, np.bool_)):
        return bool(obj)
    if isinstance(obj, (int, np.integer)):
        return int(obj)
    if isinstance(obj, (float, np.floating)):
        v = float(obj)
        return v if math.isfinite(v) else None
    return obj


def dumps(obj, **kw) -> str:
    """``json.dumps`` of :func:`strict` (``allow_nan=False``: a non-finite number can never slip through)."""
    return json.dumps(strict(obj), allow_nan=False, **kw)


def write(path, obj, **kw) -> Path:
    """Write ``obj`` as strict JSON to ``path`` atomically (a temporary file, then a rename)."""
    return write_text(path, dumps(obj, **kw) + "\n")


def write_text(path, text: str, encoding: str | None = None) -> Path:
    """Write ``text`` to ``path`` atomically (a temporary file, then a rename)."""
    path = Path(path)
    tmp = path.with_name(path.name + ".tmp")
    try:
        tmp.write_text(text, encoding=encoding)
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)   # nothing half-written stays behind
        raise
    return path


def read(path, field: str):
    """Parse a JSON input file; every way it can be unreadable is a one-line :class:`GrlsnamInputError`
    naming ``field`` (missing, a directory, not UTF-8, invalid or too deeply nested JSON, I/O error)."""
    from .errors import GrlsnamInputError

    p = Path(path)
    try:
        return json.loads(p.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise GrlsnamInputError(field, str(p), "file not found") from None
    except IsADirectoryError:
        raise GrlsnamInputError(field, str(p), "is a directory, not a file") from None
    except UnicodeDecodeError:
        raise GrlsnamInputError(field, str(p), "is not UTF-8 text") from None
    except json.JSONDecodeError as exc:
        raise GrlsnamInputError(field, str(p), f"invalid JSON at line {exc.lineno}") from None
    except RecursionError:
        raise GrlsnamInputError(field, str(p), "JSON nested too deeply") from None
    except OSError as exc:
        raise GrlsnamInputError(field, str(p), f"cannot read ({exc.strerror or type(exc).__name__})") from None


def resolve_path(path: str, base: Path | None) -> Path:
    """A path named in a JSON file (a suite): relative paths are relative to its folder ``base``."""
    return Path(path) if Path(path).is_absolute() or base is None else (base / path).resolve()
