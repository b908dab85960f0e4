"""Input errors: each names the field and the offending value; the CLI prints one line and exits 2."""


class GrlsnamInputError(ValueError):
    """Bad user input (scene file, option, map)."""

    def __init__(self, field: str, value, reason: str):
        self.field = field
        self.value = value
        self.reason = reason
        shown = repr(value)
        if len(shown) > 80:
            shown = shown[:77] + "..."
        super().__init__(f"{field}: {reason} (got {shown})")


def is_int(v) -> bool:
    """A JSON/CLI integer (``True`` is not one)."""
    return isinstance(v, int) and not isinstance(v, bool)


def is_number(v) -> bool:
    """A finite JSON/CLI number (``True`` and NaN/inf are not)."""
    import math

    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def check_output_folder(field: str, path):
    """An output folder that can be created: not an existing file and not below one; checked
    before any work. Returns it as a ``Path``."""
    from pathlib import Path

    p = Path(path)
    for q in (p, *p.parents):
        if q.exists() and not q.is_dir():
            raise GrlsnamInputError(field, str(path), f"{q} is a file, not a folder")
    return p
