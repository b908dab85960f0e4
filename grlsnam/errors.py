"""Input errors: each names the field and the offending value; the CLI prints one line and exits 2."""


class GrlsnamInputError(ValueError):
    """Bad user input (scene file, option, map)."""

    def __init__(self, field: str, value, reason: str):
        self.field = field
        self.value = value
        self.reason = reason
        try:
            shown = repr(value)
        except ValueError:   # an integer past Python's digit limit for str()
            shown = "<an integer of thousands of digits>"
        if len(shown) > 80:
            shown = shown[:77] + "..."
        super().__init__(f"{field}: {reason} (got {shown})")


def is_int(v) -> bool:
    """A JSON/CLI integer (``True`` is not one)."""
    return isinstance(v, int) and not isinstance(v, bool)


def is_number(v) -> bool:
    """A finite JSON/CLI number, numpy's included (``True`` and NaN/inf are not)."""
    import math
    import numbers

    if not isinstance(v, numbers.Real) or isinstance(v, bool):
        return False
    try:
        return math.isfinite(v)
    except OverflowError:   # an integer beyond float range (JSON allows it)
        return False


def check_output_folder(field: str, path):
    """An output folder that can be created: not an existing file and not below one; checked
    before any work. Returns it as a ``Path``."""
    from pathlib import Path

    p = Path(path)
    for q in (p, *p.parents):
        if q.exists() and not q.is_dir():
            raise GrlsnamInputError(field, str(path), f"{q} is a file, not a folder")
    return p


def check_output_file(field: str, path):
    """An output file that can be written: not an existing folder, and no file among its parents;
    checked before any work. Returns it as a ``Path``."""
    from pathlib import Path

    p = Path(path)
    if p.is_dir():
        raise GrlsnamInputError(field, str(path), "is a folder, not a file")
    check_output_folder(field, p.parent)
    return p


def require_ints(obj, prefix: str, names, minimum: int = 1):
    """Each ``obj.<name>`` an integer >= ``minimum``; else the error names ``prefix.name``."""
    for name in names:
        v = getattr(obj, name)
        if not is_int(v) or v < minimum:
            raise GrlsnamInputError(f"{prefix}.{name}", v, f"must be an integer >= {minimum}")


def require_numbers(obj, prefix: str, names, positive: bool = False):
    """Each ``obj.<name>`` a finite number >= 0 (> 0 with ``positive``); else the error names
    ``prefix.name``."""
    for name in names:
        v = getattr(obj, name)
        if not is_number(v) or v < 0 or (positive and v == 0):
            raise GrlsnamInputError(f"{prefix}.{name}", v, f"must be a finite number {'>' if positive else '>='} 0")
