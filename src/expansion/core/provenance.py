"""What produced a result: the code (git commit, dirty flag, a hash of the sources that decide a
run's numbers), the libraries' versions and the machine. Every summary records it, and a finished
run is reused only when its code hash matches the running code."""
from __future__ import annotations

import functools
import hashlib
import os
import platform
import subprocess
from importlib import metadata
from pathlib import Path

import numba
import numpy

PACKAGE = Path(__file__).resolve().parents[1]          # src/expansion
REPO = PACKAGE.parents[1]                              # the checkout (editable install)
# the sources that decide a run's numbers: not the studies, the CLI or the drawing
RUN_SOURCES = ("core", "methods", "api.py")


@functools.lru_cache(maxsize=1)
def code_hash() -> str:
    """sha256 (first 16 hex digits) of every file that decides a run's numbers: core/, methods/,
    api.py and the LAMMPS decks. Two runs with the same hash ran the same code."""
    h = hashlib.sha256()
    files = []
    for part in RUN_SOURCES:
        p = PACKAGE / part
        files += sorted(p.rglob("*.py")) if p.is_dir() else [p]
    decks = REPO / "lammps_inputs"
    files += sorted(decks.glob("*")) if decks.is_dir() else []
    for f in files:
        h.update(str(f.relative_to(REPO if f.is_relative_to(REPO) else f.parent)).encode())
        h.update(f.read_bytes())
    return h.hexdigest()[:16]


@functools.lru_cache(maxsize=1)
def source_hash() -> str:
    """sha256 (first 16 hex digits) of every source file of the package and the LAMMPS decks: what a
    cluster worker must share with its client (the studies that run there included)."""
    h = hashlib.sha256()
    decks = REPO / "lammps_inputs"
    files = sorted(PACKAGE.rglob("*.py")) + (sorted(decks.glob("*")) if decks.is_dir() else [])
    for f in files:
        h.update(str(f.relative_to(REPO if f.is_relative_to(REPO) else f.parent)).encode())
        h.update(f.read_bytes())
    return h.hexdigest()[:16]


@functools.lru_cache(maxsize=1)
def git() -> dict:
    """The checkout's commit and whether the run sources differ from it (None outside git)."""
    def call(*args):
        return subprocess.run(["git", "-C", str(REPO), *args], capture_output=True, text=True, timeout=10)
    try:
        head = call("rev-parse", "HEAD")
        if head.returncode != 0:
            return dict(commit=None, dirty=None)
        status = call("status", "--porcelain", "--", "src", "lammps_inputs")
        return dict(commit=head.stdout.strip(), dirty=bool(status.stdout.strip()))
    except (OSError, subprocess.SubprocessError):
        return dict(commit=None, dirty=None)


@functools.lru_cache(maxsize=1)
def machine() -> dict:
    """CPU model, cores and host name."""
    model = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                model = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return dict(cpu=model, cores=cores(), node=platform.node())


def cores() -> int:
    """The cores this process may run on."""
    try:
        return len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        return os.cpu_count() or 1


def available_memory() -> float | None:
    """Bytes of memory available now (MemAvailable), or None where unknown."""
    try:
        for line in Path("/proc/meminfo").read_text().splitlines():
            if line.startswith("MemAvailable:"):
                return float(line.split()[1]) * 1024.0
    except (OSError, ValueError, IndexError):
        pass
    return None


def package_version() -> str:
    try:
        return metadata.version("expansion")
    except metadata.PackageNotFoundError:
        return "0+unknown"


@functools.lru_cache(maxsize=1)
def versions() -> dict:
    """Python, NumPy and numba versions, and the package's."""
    return dict(expansion=package_version(), python=platform.python_version(), numpy=numpy.__version__,
                numba=numba.__version__, platform=platform.platform())
