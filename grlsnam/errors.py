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
