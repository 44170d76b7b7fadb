"""Lucy's w(r) as a LAMMPS table, written once and kept in a cache.

SPAM's pair style ``table`` reads a table that ``pair_write`` writes from the Lepton expression
(``lammps_inputs/lucy_table.lmp``). ``pair_style lepton`` evaluates its expression anew for each
point pair_write asks for, so the default 2000 points took 1.6 s of every SPAM run here (a
SPAM n = 64 run to its first maximum takes 3 s). The table depends only on h, the point count
and the LAMMPS build, so it is written once, by that same deck file, into a cache folder beside
numba's (the package's ``__pycache__``, or ``$EXPANSION_CACHE_DIR``), under a name that carries all
three; a run hands its path to the deck, which then skips pair_write. The bytes a run reads are the
bytes pair_write wrote, so results are unchanged (tested).

A table is written into a fresh temporary folder inside the cache and renamed into place, so a
reader never sees half a file and two runs writing at once both leave a whole one. Nothing else is
deleted: only that table (if a write failed) and the folder, by rmdir, which refuses a non-empty
one. Where the cache cannot be written, the deck writes the table in the run's own folder, as
before.
"""
from __future__ import annotations

import os
import tempfile
from importlib import metadata
from pathlib import Path

from expansion.core import resources
from expansion.methods.lammps.runner import lammps_module, lammps_version

CACHE_ENV = "EXPANSION_CACHE_DIR"


def cache_folder() -> Path:
    """Where cached tables live: ``$EXPANSION_CACHE_DIR`` if set, else this package's ``__pycache__``."""
    env = os.environ.get(CACHE_ENV)
    return Path(env) if env else Path(__file__).resolve().parent / "__pycache__"


def table_name(h: float, points: int) -> str:
    try:
        build = metadata.version("lammps")       # the wheel's version names its build
    except metadata.PackageNotFoundError:        # a LAMMPS installed without package metadata
        build = lammps_version()
    return f"lucy-h{float(h)!r}-n{int(points)}-lammps{build}.table"


def lucy_table(h: float, points: int) -> Path | None:
    """The cached table for range h and ``points`` points, written now if missing; None when
    the cache folder cannot be written (the deck then writes its own table)."""
    folder = cache_folder()
    path = folder / table_name(h, points)
    if path.is_file():
        return path
    try:
        folder.mkdir(parents=True, exist_ok=True)
        stage = Path(tempfile.mkdtemp(prefix=".lucy-table-", dir=folder))
    except OSError:
        return None
    written = stage / "lucy.table"
    try:
        _write(written, h, points)
        os.replace(written, path)
    finally:
        # Remove only what this call made: its table if it is still there (a failed write), then
        # the folder mkdtemp made, which rmdir removes only if it is empty (else it stays).
        written.unlink(missing_ok=True)
        try:
            stage.rmdir()
        except OSError:
            pass
    return path


def _write(target: Path, h: float, points: int) -> None:
    """Run lucy_table.lmp in a bare 2-D box (pair_write needs a box, no atoms)."""
    lmp = lammps_module().lammps(cmdargs=["-log", "none", "-screen", "none", "-nocite"])
    try:
        for command in ("units lj", "dimension 2", "boundary p p p", "atom_style atomic",
                        f"region cell block {-4 * h!r} {4 * h!r} {-4 * h!r} {4 * h!r} -0.5 0.5",
                        "create_box 1 cell", "mass * 1.0", f"variable h index {float(h)!r}",
                        f"variable w0 equal 5/(PI*{float(h)!r}^2)", f"variable table_n index {int(points)}",
                        f"variable table_file index {target}"):
            lmp.command(command)
        lmp.file(str(resources.decks() / "lucy_table.lmp"))
    finally:
        lmp.close()
    if not target.is_file():
        raise RuntimeError(f"LAMMPS wrote no table to {target}")
