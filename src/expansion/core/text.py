"""Numbers in tables and terminal lines: one formatter."""
from __future__ import annotations

import math


def number(v, fmt: str = "{:.4g}") -> str:
    """``v`` formatted with ``fmt``; '-' for a missing (None) or non-finite value."""
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "-"
    return fmt.format(v)


def cell(v) -> str:
    """A table cell: numbers by :func:`number`, anything else as text."""
    return number(v) if v is None or isinstance(v, float) else str(v)
