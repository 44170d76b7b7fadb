"""Record: what a run produced, time series plus metadata; atomic save and load.

On disk a Record is a folder with ``history.csv`` (one column per time
series, ``t`` first; each number as the shortest
text that reads back to the same double) and ``summary.json`` (parameters, versions, wall time,
extrema, status). Snapshots, when a scene asks for them, go to
``snapshots.npz``, and the scored fields of a scene with an exact answer
(time -> name -> (x, y, values, dA)) to ``fields.npz``. Every file is written to
a temporary name and renamed, so a folder never holds a half-written result.
"""
from __future__ import annotations

import csv
import io
import json
import math
import os
import tempfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np


@dataclass
class Record:
    """Time series ``columns`` (equal-length 1-D arrays, ``t`` among them),
    ``meta`` (a JSON-able dict) and optional ``snapshots`` (time -> positions: particles (N, 2),
    mesh nodes (n, n, 2)), in increasing time."""

    columns: dict[str, np.ndarray]
    meta: dict
    snapshots: dict[float, np.ndarray] = field(default_factory=dict)
    fields: dict[float, dict] = field(default_factory=dict)   # time -> name -> (x, y, values, dA)

    @property
    def t(self) -> np.ndarray:
        return self.columns["t"]

    def __getitem__(self, key: str) -> np.ndarray:
        return self.columns[key]

    # -- disk ---------------------------------------------------------------
    def save_history(self, path: str | os.PathLike) -> Path:
        """The time series alone, as CSV (``t`` and one column per series), atomically."""
        path = Path(path)
        names = list(self.columns)
        data = np.column_stack([np.asarray(self.columns[k], dtype=float) for k in names]) \
            if names else np.empty((0, 0))
        text = "\n".join([",".join(names)] + [",".join(map(repr, row)) for row in data.tolist()]) + "\n"
        atomic_write(path, lambda f: f.write(text))
        return path

    def save(self, folder: str | os.PathLike) -> Path:
        folder = Path(folder)
        folder.mkdir(parents=True, exist_ok=True)
        self.save_history(folder / "history.csv")
        if self.snapshots:
            atomic_write(folder / "snapshots.npz", lambda f: np.savez_compressed(f, **snapshot_arrays(self.snapshots)),
                         binary=True)
        if self.fields:
            atomic_write(folder / "fields.npz", lambda f: np.savez_compressed(f, **field_arrays(self.fields)), binary=True)
        atomic_write(folder / "summary.json", lambda f: f.write(to_json(self.meta, indent=2) + "\n"))
        return folder

    @classmethod
    def load(cls, folder: str | os.PathLike) -> "Record":
        folder = Path(folder)
        meta = json.loads((folder / "summary.json").read_text())
        with open(folder / "history.csv") as f:
            names = f.readline().strip().split(",")
        data = np.loadtxt(folder / "history.csv", delimiter=",", skiprows=1, ndmin=2)
        columns = {k: data[:, i] for i, k in enumerate(names)}
        snaps, fields = {}, {}
        if (folder / "snapshots.npz").exists():
            with np.load(folder / "snapshots.npz") as z:
                snaps = snapshots_of({k: z[k] for k in z.files})
        if (folder / "fields.npz").exists():
            with np.load(folder / "fields.npz") as z:
                fields = fields_of({k: z[k] for k in z.files})
        return cls(columns, meta, snaps, fields)


def snapshot_arrays(snaps: dict) -> dict:
    """Snapshots (time -> array) as named arrays for an .npz: ``times`` and ``x0``, ``x1``, ..."""
    times = sorted(snaps)
    return dict(times=np.asarray(times, dtype=float), **{f"x{i}": np.asarray(snaps[t]) for i, t in enumerate(times)})


def snapshots_of(arrays: dict) -> dict:
    """The inverse of :func:`snapshot_arrays` (time -> array). A file of the earlier layout (names
    ``X_t<time>``, and ``X_final`` for a final mesh whose time it did not keep: read as time inf)
    is read too."""
    if "times" in arrays:
        return {float(t): arrays[f"x{i}"] for i, t in enumerate(arrays["times"])}
    old = {float(k[3:]): v for k, v in arrays.items() if k.startswith("X_t")}
    if "X_final" in arrays:
        old[math.inf] = arrays["X_final"]
    return dict(sorted(old.items()))


FIELD_PARTS = ("x", "y", "values", "dA")


def field_arrays(fields: dict) -> dict:
    """Fields (time -> name -> (x, y, values, dA)) as named arrays: ``times`` and ``<i>:<name>:<part>``."""
    times = sorted(fields)
    out = dict(times=np.asarray(times, dtype=float))
    for i, t in enumerate(times):
        for name, parts in fields[t].items():
            out.update({f"{i}:{name}:{p}": np.asarray(a, dtype=float) for p, a in zip(FIELD_PARTS, parts)})
    return out


def fields_of(arrays: dict) -> dict:
    """The inverse of :func:`field_arrays`."""
    out = {}
    for i, t in enumerate(arrays.get("times", [])):
        names = {k.split(":")[1] for k in arrays if k.startswith(f"{i}:")}
        out[float(t)] = {n: tuple(arrays[f"{i}:{n}:{p}"] for p in FIELD_PARTS) for n in sorted(names)}
    return out


def nearest(snaps: dict, t: float) -> tuple[float, np.ndarray]:
    """(time, array) of the snapshot nearest time ``t``."""
    when = min(snaps, key=lambda s: abs(s - t))
    return when, snaps[when]


def _clean(obj):
    """JSON-able copy: numpy scalars to Python, NaN/inf to None."""
    if isinstance(obj, dict):
        return {str(k): _clean(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_clean(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return _clean(obj.tolist())
    if isinstance(obj, np.generic):
        obj = obj.item()
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    return obj


def to_json(meta: dict, indent: int | None = None) -> str:
    return json.dumps(_clean(meta), indent=indent)


def write_csv(path: str | os.PathLike, rows: list[dict], fields: list[str] | None = None) -> Path:
    """Rows of dicts as a CSV (header from ``fields`` or the first row), atomically."""
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=fields or list(rows[0]))
    w.writeheader()
    w.writerows(rows)
    return atomic_write(path, lambda f: f.write(buf.getvalue()))


def atomic_write(path: str | os.PathLike, write, binary: bool = False) -> Path:
    """Write ``path`` atomically: ``write(f)`` fills a temporary file beside it, which is then
    renamed over ``path``; on any failure (an interrupt included) the temporary file goes and
    ``path`` is untouched. The one file writer of the package."""
    path = Path(path)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix="." + path.name, suffix=".tmp")
    try:
        with os.fdopen(fd, "wb" if binary else "w") as f:
            write(f)
        os.chmod(tmp, 0o644)  # mkstemp makes 0600; results are for sharing
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
    return path
