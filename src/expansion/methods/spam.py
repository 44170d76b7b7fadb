"""SPAM: conventional smooth particles, run in LAMMPS as Lucy-potential pair MD.

With P = rho^2/2 (e = rho/2) the smooth-particle equation of motion
dv_i/dt = -m sum_j (P_i/rho_i^2 + P_j/rho_j^2) grad_i w_ij reduces to
dv_i/dt = -m sum_j grad_i w(r_ij): Newton's equations for the pair potential
w(r) (docs/physics.md 3). LAMMPS integrates them with velocity Verlet; the internal
energy sum_i rho_i/2 is LAMMPS's pe plus the self terms N w(0)/2.

Choices (measurements in docs/decisions.md):

* pair style ``table`` (spline, 2000 points, written from the Lepton
  expression by ``pair_write``, once, into a cache: ``lammps/tables.py``): same energies as
  ``lepton`` to 1e-12 and about 2.4 times faster;
* dt = 0.2, by the rule in docs/decisions.md (``expansion bench --part defaults``): each extremum's shift from
  dt = 0.05 at most a tenth of its resolution error, or the chaos floor, at n = 64, 128, 256;
  energy drift 6e-6 to 1.3e-5 per Table I run; a factor 3.7 below the stress test's stable step;
* OpenMP threads: 2 (the OPENMP package's ``/omp`` styles).
"""
from __future__ import annotations

from dataclasses import dataclass

from expansion.core.errors import InputError
from expansion.core.params import check, option
from expansion.methods.lammps.decks import deck_variables, resume_from, write_data
from expansion.methods.lammps.runner import LammpsSession
from expansion.methods.lammps.sampling import numba_threads, hook_steps, run_lammps_method
from expansion.methods.lammps.tables import lucy_table

PAIR_STYLES = ("table", "lepton")


@dataclass(frozen=True)
class Params:
    """SPAM settings; every field is a CLI flag (``--dt``, ``--pair-style``, ...)."""

    dt: float = option(0.2, "time step (velocity Verlet)", low=0.0, low_open=True)
    pair_style: str = option("table", "LAMMPS pair style for Lucy's w: tabulated spline or exact Lepton",
                             choices=PAIR_STYLES)
    table_n: int = option(2000, "points of the tabulated w (pair style table)", low=100)
    threads: int = option(2, "OpenMP threads of the pair style and numba threads of the K samples (0: the "
                          "plain style, one thread)", low=0, run_only=True)

    def __post_init__(self):
        check(self)


def validate(problem, scene, params) -> None:
    """Before any work: the box must hold the diagnostics' minimum image (L >= 2 h)."""
    L = problem.box("particles")
    if L < 2 * problem.h:
        raise InputError(f"n = {problem.n} is too small for SPAM: the box L = {L:g} must be at least "
                         f"2 h = {2 * problem.h:g}")


def memory_bytes(problem, params) -> float:
    """Peak memory: ~180 MB of libraries, ~700 B per atom measured at n = 128; 1 KB per atom
    (LAMMPS's neighbour lists and the K grid of 3.61 cells per atom) leaves a margin."""
    return 2.5e8 + 1.0e3 * problem.particles()


def open_session(problem, scene, params: Params, workdir, checkpoint=None, hooked: bool = True):
    """(session, resumed): LAMMPS set up on the lattice (or the checkpoint's restart) at t = 0 forces,
    with the sampling hook at the scene's cadence (``hooked``; without it a caller steps and reads
    between runs)."""
    x, L = problem.lattice()
    data = str(workdir / f"spam-n{problem.n}.data")
    write_data(data, x, L, f"{problem.name} lattice, n = {problem.n}, L = {L:g} (expansion)")
    deck = dict(pair=params.pair_style, table_n=params.table_n)
    table = lucy_table(problem.h, params.table_n) if params.pair_style == "table" else None
    if table is not None:
        deck["table_file"] = str(table)   # the cached table: the deck skips pair_write
    variables = deck_variables(problem, scene, data, params.dt, params.threads, **deck)
    resumed, variables = resume_from(checkpoint, variables)
    hook = hook_steps(scene, L, params.dt) if hooked else None
    return LammpsSession("in.spam", variables, workdir, hook_every=hook), resumed


def run(problem, scene, params: Params, workdir, progress=None, checkpoint=None):
    """Advance the particles in LAMMPS, recording what ``scene`` asks for."""
    with numba_threads(params.threads):   # the K deposits on the run's threads too
        session, resumed = open_session(problem, scene, params, workdir, checkpoint)
        record = run_lammps_method(session, problem, scene, params, problem.box("particles"), progress=progress,
                                   checkpoint=checkpoint, resumed=resumed)
    record.meta["threads"] = max(1, params.threads)   # OpenMP threads (0: the plain styles, one)
    return record
