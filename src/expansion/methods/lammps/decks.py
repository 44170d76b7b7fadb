"""What the Python driver hands the LAMMPS decks: the data file and the ``-var`` values.

The decks (``lammps_inputs/in.spam``, ``in.spam_m``) hold every default; the driver passes the
values of the run's Params and Scene as ``-var NAME VALUE``, generated here from the same
dataclasses, so ``lmp -in lammps_inputs/in.spam -var ...`` with these values is the same run.
``dump_every`` is in time units in the deck and in the CLI alike.
"""
from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from expansion.core import folders
from expansion.core.errors import InputError
from expansion.core.problem import Problem
from expansion.core.record import atomic_write

DUMP_FILE = folders.DUMP   # traj.lammpsdump.gz: MDAnalysis recognises *.lammpsdump(.gz) without format=


def write_data(path: str | os.PathLike, x: np.ndarray, L: float, title: str, e: np.ndarray | None = None) -> Path:
    """LAMMPS data file of unit-mass particles at rest in the periodic 2-D box [-L/2, L/2)^2,
    positions to round-off (%.17g), written atomically.

    ``e`` None: ``atom_style atomic``. Otherwise ``atom_style sph`` with esph = e (the internal
    energy per unit mass) and rho = 0 (SPAM_M keeps other per-atom state there).
    """
    N = len(x)
    style = "atomic" if e is None else "sph"
    lines = [f"LAMMPS data file: {title}", "", f"{N} atoms", "1 atom types", "",
             f"{-L / 2:.17g} {L / 2:.17g} xlo xhi", f"{-L / 2:.17g} {L / 2:.17g} ylo yhi",
             "-0.5 0.5 zlo zhi", "", "Masses", "", "1 1.0", "", f"Atoms # {style}", ""]
    if e is None:
        body = "\n".join(f"{i + 1} 1 {x[i, 0]:.17g} {x[i, 1]:.17g} 0.0" for i in range(N))
    else:  # atom-ID type rho esph cv x y z
        body = "\n".join(f"{i + 1} 1 0.0 {e[i]:.17g} 1.0 {x[i, 0]:.17g} {x[i, 1]:.17g} 0.0" for i in range(N))
    return atomic_write(path, lambda f: f.write("\n".join(lines) + "\n" + body + "\n"))


def deck_variables(problem, scene, data: str, dt: float, threads: int, **deck) -> dict:
    """The ``-var`` values for this run: size, data file, dt, h, threads, dump spacing, and any
    further deck variables of the method (``pair``, ``table_n``, ``skin``). ``t_end = 0``: the deck
    only sets up; the driver steps."""
    return dict(n=problem.n, lattice=0, data=data, dt=repr(dt), h=repr(problem.h), threads=threads, t_end=0,
                dump_every=repr((scene.dump_every or 0) if scene.dump_format == "lammps" else 0), dump_file=DUMP_FILE,
                **deck)


def resume_from(checkpoint, variables: dict):
    """(resumed, variables): the checkpoint's (loop, cols, snaps) and the deck variables that start
    LAMMPS from its restart file; (None, variables) when there is no checkpoint to resume."""
    saved = checkpoint.load() if checkpoint is not None else None
    if saved is None:
        return None, variables
    _, loop, cols, snaps = saved
    restart = checkpoint.restart_path(loop)
    if not restart.exists():
        raise InputError(f"checkpoint {checkpoint.path} names a LAMMPS restart file {restart} that is missing")
    return (loop, cols, snaps), dict(variables, resume=1, restart=str(restart.resolve()))


def write_lattice(n: int, out: str | os.PathLike) -> tuple[Path, int, float]:
    """The mapped lattice of size n as a LAMMPS data file at ``out`` (path, N, L). An existing file is
    replaced only if this program wrote it (its title line ends in "(expansion)")."""
    prob = Problem(n)
    path = Path(out)
    if path.is_dir() or str(out).endswith(os.sep):
        raise InputError(f"--out {out} is a folder; give the data file's name, e.g. {Path(out) / f'spam-n{n}.data'}")
    if path.exists():
        with open(path, errors="replace") as f:
            first = f.readline()
        if not (first.startswith("LAMMPS data file:") and first.rstrip().endswith("(expansion)")):
            raise InputError(f"refusing to replace {out}: it is not a data file written by expansion")
    if not path.parent.is_dir():
        raise InputError(f"cannot write {out}: folder {path.parent} does not exist")
    x, L = prob.lattice()
    try:
        write_data(path, x, L, f"sinusoid lattice, n = {n}, L = {L:g} (expansion)")
    except OSError as exc:
        raise InputError(f"cannot write {out}: {exc.strerror or exc}") from None
    return path, prob.N, L
