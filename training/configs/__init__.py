"""Shipped training configs (JSON, format ``grlsnam-train``)."""

from pathlib import Path

DEFAULT_CONFIG = Path(__file__).resolve().parent / "default.json"  # the shipped checkpoint's config
