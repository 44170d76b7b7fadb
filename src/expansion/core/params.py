"""Method settings as frozen dataclasses whose fields carry their own help, choices and bounds.

Every method's ``Params`` declares its fields with :func:`option`; :func:`check` validates an
instance from that metadata (type, finite, choices, bounds) and raises :class:`InputError` naming
the field, so the CLI, the Python API and a stored summary are checked by one rule. The CLI builds
its flags, their help and their choices from the same metadata.
"""
from __future__ import annotations

import dataclasses
import math
import typing

from expansion.core.errors import InputError


def option(default, help: str, choices: tuple | None = None, low: float | None = None,
           high: float | None = None, low_open: bool = False, run_only: bool = False):
    """A Params field: ``help`` for --help, ``choices`` for strings, bounds [low, high] (``low_open``:
    the low bound excluded). ``run_only`` marks settings that change how a run executes, not what it
    computes (threads, compiled kernels): they stay out of the run's folder name."""
    return dataclasses.field(default=default, metadata=dict(help=help, choices=choices, low=low, high=high,
                                                            low_open=low_open, run_only=run_only))


def kinds(cls) -> dict[str, type]:
    """Field name -> its declared type (bool, int, float or str)."""
    return typing.get_type_hints(cls)


def coerce(cls, values: dict) -> dict:
    """``values`` with ints given for float fields made floats; a wrong type is an InputError."""
    hints = kinds(cls)
    out = {}
    for k, v in values.items():
        kind = hints.get(k)
        if kind is float and isinstance(v, int) and not isinstance(v, bool):
            v = float(v)
        if kind is not None and not (isinstance(v, kind) and not (kind is not bool and isinstance(v, bool))):
            raise InputError(f"{k.replace('_', '-')} must be {_kind_name(kind)}, got {v!r}")
        out[k] = v
    return out


def _kind_name(kind) -> str:
    return {bool: "true or false", int: "an integer", float: "a number", str: "a word"}.get(kind, str(kind))


def check(p) -> None:
    """Validate a Params instance from its fields' metadata; InputError names the first bad field."""
    hints = kinds(type(p))
    for f in dataclasses.fields(p):
        v, meta, kind = getattr(p, f.name), f.metadata, hints[f.name]
        name = f.name.replace("_", "-")
        if kind is not bool and isinstance(v, bool) or not isinstance(v, kind):
            raise InputError(f"{name} must be {_kind_name(kind)}, got {v!r}")
        if kind in (int, float):
            if not math.isfinite(v):
                raise InputError(f"{name} must be a finite number, got {v!r}")
            low, high = meta.get("low"), meta.get("high")
            if low is not None and (v <= low if meta.get("low_open") else v < low):
                raise InputError(f"{name} must be {'>' if meta.get('low_open') else '>='} {low:g}, got {v!r}")
            if high is not None and v > high:
                raise InputError(f"{name} must be <= {high:g}, got {v!r}")
        if meta.get("choices") and v not in meta["choices"]:
            raise InputError(f"{name} must be one of {', '.join(meta['choices'])}, got {v!r}")


def non_default(p) -> dict:
    """The fields of ``p`` that differ from their defaults (run-only settings excluded)."""
    return {f.name: getattr(p, f.name) for f in dataclasses.fields(p)
            if not f.metadata.get("run_only") and getattr(p, f.name) != f.default}


def describe(cls) -> list[str]:
    """One help line per field: flag, default, choices or bounds, help."""
    lines = []
    for f in dataclasses.fields(cls):
        m = f.metadata
        flag = "--[no-]" + f.name.replace("_", "-") if isinstance(f.default, bool) else "--" + f.name.replace("_", "-")
        default = ("on" if f.default else "off") if isinstance(f.default, bool) else f"{f.default:g}" \
            if isinstance(f.default, float) else str(f.default)
        extra = f" ({'|'.join(m['choices'])})" if m.get("choices") else ""
        lines.append(f"{flag} [{default}]{extra}: {m.get('help', '')}")
    return lines
