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

from expansion.core import resources

PACKAGE = resources.PACKAGE                            # .../expansion
# the sources that decide a run's numbers: not the studies, the CLI or the drawing
RUN_SOURCES = ("core", "methods", "api.py")


def _hash(files: list[Path], decks: list[Path]) -> str:
    """sha256 (first 16 hex digits) of the files' names and bytes: the package's sources by their
    path in the package, the decks as ``lammps_inputs/NAME`` (the same in a wheel and a checkout)."""
    h = hashlib.sha256()
    for f in files + decks:
        h.update(str(Path("lammps_inputs") / f.name if f in decks else f.relative_to(PACKAGE)).encode())
        h.update(f.read_bytes())
    return h.hexdigest()[:16]


def _decks() -> list[Path]:
    try:
        return resources.files("decks")
    except FileNotFoundError:
        return []


@functools.lru_cache(maxsize=1)
def code_hash() -> str:
    """sha256 (first 16 hex digits) of every file that decides a run's numbers: core/, methods/,
    api.py and the LAMMPS decks. Two runs with the same hash ran the same code."""
    files = []
    for part in RUN_SOURCES:
        p = PACKAGE / part
        files += sorted(p.rglob("*.py")) if p.is_dir() else [p]
    return _hash(files, _decks())


@functools.lru_cache(maxsize=1)
def source_hash() -> str:
    """sha256 (first 16 hex digits) of every source file of the package and the LAMMPS decks: what a
    cluster worker must share with its client (the studies that run there included)."""
    return _hash(sorted(f for f in PACKAGE.rglob("*.py") if resources.PACKAGED["analysis"] not in f.parts), _decks())


@functools.lru_cache(maxsize=1)
def git() -> dict:
    """The checkout's commit and whether the run sources differ from it (None for a wheel, or outside git)."""
    repo = resources.checkout()
    if repo is None:
        return dict(commit=None, dirty=None)

    def call(*args):
        return subprocess.run(["git", "-C", str(repo), *args], capture_output=True, text=True, timeout=10)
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
