"""Numbers in tables and terminal lines, and the tables themselves: one formatter, one table."""
from __future__ import annotations

import math


def number(v, fmt: str = "{:.4g}") -> str:
    """``v`` formatted with ``fmt``; '-' for a missing (None) or non-finite value."""
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "-"
    return fmt.format(v)


def plus_minus(v, e) -> str:
    """``v +- e`` with as many decimals as ``e``'s first two digits need; '-' for a missing ``v``."""
    if v is None:
        return "-"
    digits = max(1, -int(math.floor(math.log10(e))) + 1) if e and math.isfinite(e) and e > 0 else 4
    return f"{v:.{digits}f} +- {e:.1g}" if e and math.isfinite(e) else f"{v:.4g}"


def setting(v) -> str:
    """A setting as a run's folder name writes it (``on``/``off``, 0.05, 1e-06, winslow)."""
    if isinstance(v, bool):
        return "on" if v else "off"
    if isinstance(v, float):
        return f"{v:.2f}" if 0.01 <= abs(v) < 1 and round(v, 2) == v else f"{v:g}"
    return str(v)


def cell(v) -> str:
    """A table cell: numbers by :func:`number`, anything else as text."""
    return number(v) if v is None or isinstance(v, float) else str(v)


def table(header: list[str], rows, fmt=str) -> list[str]:
    """A markdown table: the header line, its rule, a line per row (each cell as ``fmt`` gives it;
    :func:`cell` formats numbers). Every page the package writes builds its tables here."""
    return [row_line(header), "|" + "---|" * len(header)] + [row_line([fmt(c) for c in r]) for r in rows]


def row_line(cells) -> str:
    """One table line: ``| a | b |`` (an empty cell ``| |``)."""
    return "|" + "|".join(f" {c} " if str(c) else " " for c in cells) + "|"
