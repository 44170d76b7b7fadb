"""One LAMMPS session: load the library and drive a deck.

The PyPI ``lammps`` wheel links ``liblammps.so`` against ``libmpi.so.12``,
which the ``mpich`` wheel installs in the environment's ``lib/`` folder, off
the loader's search path. :func:`lammps_module` preloads it with
``RTLD_GLOBAL`` (once, here and nowhere else) and then imports ``lammps``.

The Python driver runs the very deck that ``lmp -in lammps_inputs/in.spam``
runs, with ``t_end = 0`` so the deck only sets up; the driver then attaches
any Python fix, runs ``run 0`` (forces at t = 0) and advances with
``run K pre no post no``, which continues the same trajectory step for step.

The samples are taken inside the run, not between runs: every new ``run``
computes the forces of its first step again in its set-up (one more pair
pass; 1.0-1.5 s of a 7 s ``lmp`` run at n = 128 with one run per sample).
A session made with ``hook_every = k`` adds a ``fix external`` whose callback
(:attr:`LammpsSession.on_step`) LAMMPS calls at ``post_force`` of every k-th
step, and a ``fix halt`` that ends the run at the end of a step on which the
callback asked it to. There LAMMPS holds the step's final positions and
forces but the half-step velocities; the session's accessors hand out the
step's final velocities (see :meth:`LammpsSession.local_velocities`) and its
energy (:meth:`LammpsSession.internal_energy`), the very numbers a run that
ended at that step would give.
"""
from __future__ import annotations

import ctypes
import glob
import os
import sys
from importlib import metadata
from pathlib import Path

import numpy as np

from expansion.core import resources, runtime
from expansion.core.errors import LammpsError

_LAMMPS = None


class LammpsUnavailable(RuntimeError):
    """LAMMPS's Python module or shared library cannot be loaded."""


def _libmpi_candidates() -> list[str]:
    found = []
    for prefix in {sys.prefix, sys.base_prefix}:
        found += glob.glob(os.path.join(prefix, "lib", "libmpi.so.12"))
    try:  # wherever pip put the mpich wheel's files
        for f in metadata.files("mpich") or ():
            if f.name == "libmpi.so.12":
                found.append(str(f.locate()))
    except Exception:
        pass
    return found


def lammps_module():
    """The ``lammps`` Python module, with libmpi preloaded; raises LammpsUnavailable."""
    global _LAMMPS
    if _LAMMPS is not None:
        return _LAMMPS
    runtime.configure()   # OMP_WAIT_POLICY must be set before LAMMPS's libgomp loads
    errors = []
    for lib in _libmpi_candidates():
        try:
            ctypes.CDLL(lib, mode=ctypes.RTLD_GLOBAL)
            break
        except OSError as exc:
            errors.append(str(exc))
    try:
        import lammps   # deferred: liblammps.so needs libmpi.so.12 loaded (RTLD_GLOBAL) first
        probe = lammps.lammps(cmdargs=["-log", "none", "-screen", "none", "-nocite"])
        probe.close()
    except Exception as exc:  # ImportError, OSError from the loader
        hint = "; ".join(errors) or "no libmpi.so.12 found in this environment"
        raise LammpsUnavailable(f"cannot load LAMMPS ({exc}); {hint}. "
                                "Install it with `make setup` (pip install 'lammps[mpi]').") from exc
    _LAMMPS = lammps
    return lammps


def lammps_version() -> str:
    lmp = lammps_module().lammps(cmdargs=["-log", "none", "-screen", "none", "-nocite"])
    try:
        return str(lmp.version())
    finally:
        lmp.close()


_LIB = None   # the LAMMPS library of the last session closed


def mpi_size() -> int:
    """The number of MPI ranks of this run (mpich's PMI_SIZE), 1 otherwise."""
    for var in ("PMI_SIZE", "OMPI_COMM_WORLD_SIZE"):
        if var in os.environ:
            return int(os.environ[var])
    return 1


def mpi_finalize() -> None:
    """End MPI in a process that ran LAMMPS on several ranks, once, at its end. A rank that left
    without MPI_Finalize let mpiexec kill the other ranks still shutting down (exit 9, "BAD
    TERMINATION ... Killed (signal 9)"), in about one run in five, after the results were written."""
    global _LIB
    if _LIB is not None and mpi_size() > 1:
        _LIB.lammps_mpi_finalize()
        _LIB = None


def mpi_rank() -> int:
    """This process's MPI rank under mpirun (mpich's PMI_RANK), 0 otherwise."""
    for var in ("PMI_RANK", "OMPI_COMM_WORLD_RANK"):
        if var in os.environ:
            return int(os.environ[var])
    return 0


class LammpsSession:
    """A LAMMPS instance running ``deck`` with ``variables`` as ``-var`` values.

    Parameters
    ----------
    deck : file name among the decks (``in.spam``; :func:`expansion.core.resources.decks`).
    variables : name -> value, passed as ``-var``; ``decks`` is added.
    workdir : where LAMMPS writes its log and any table or dump file.
    before_setup : optional ``f(lmp)`` called after the deck, before ``run 0``
        (to register a ``fix external`` callback).
    hook_every : if given, :attr:`on_step` ``(step) -> stop`` is called inside the runs at every
        ``hook_every``-th step (not at a run's first step, which the previous run ended on); a
        true ``stop`` ends the run at the end of that step. Thermo output (so the pair energy) is
        at the same steps.
    """

    HOOK, HALT = "expansion_hook", "expansion_halt"

    def __init__(self, deck: str, variables: dict, workdir: str | os.PathLike, before_setup=None,
                 hook_every: int | None = None):
        lammps = lammps_module()
        self._styles = (lammps.LMP_STYLE_GLOBAL, lammps.LMP_TYPE_SCALAR)
        self.workdir = Path(workdir).resolve()
        self.hook_every, self.on_step, self.hook_error = hook_every, None, None
        self._in_hook, self._run_from, self._u_offset = False, None, None
        self.runs = 0
        decks = resources.decks()
        variables = dict(variables, decks=str(decks))
        if hook_every:
            variables["thermo_every"] = int(hook_every)   # the pair energy is tallied on thermo steps
        args = ["-log", str(self.workdir / "log.lammps"), "-screen", "none", "-nocite"]
        for k, v in variables.items():
            args += ["-var", str(k), str(v)]
        cwd = os.getcwd()
        os.chdir(self.workdir)  # relative file names in the deck land in workdir
        try:
            self.lmp = lammps.lammps(cmdargs=args)
            self.lmp.file(str(decks / deck))
            if before_setup is not None:
                before_setup(self.lmp)
            if hook_every:
                self._add_hook(int(hook_every))
            self.lmp.command("run 0 post no")
        except Exception as exc:
            self.close()
            raise LammpsError(f"LAMMPS could not set up {deck}: {_first_line(exc)}") from None
        finally:
            os.chdir(cwd)
        self.step = int(self.lmp.extract_global("ntimestep"))  # 0, or the restart's step
        self._stale = False

    def _add_hook(self, every: int) -> None:
        """The in-run hook: a ``fix external`` called every ``every`` steps, after the deck's fixes
        (so after a Python fix's forces), and a ``fix halt`` checked at the end of the same steps.
        The hook adds no force: its force array is kept zero, and added (zeros) on its own steps only."""
        self.lmp.command(f"fix {self.HOOK} all external pf/callback {every} {every}")
        self.lmp.command(f"variable {self.HALT} internal 0")
        self.lmp.command(f"fix {self.HALT} all halt {every} v_{self.HALT} > 0.5 error continue message no")
        self.lmp.set_fix_external_callback(self.HOOK, self._post_force)

    def _post_force(self, caller, step, nlocal, tag, x, f):
        """LAMMPS's call at post_force. An exception is kept (ctypes would print and drop it), ends
        the run, and is raised by :meth:`run`."""
        f[:, :] = 0.0
        if self.on_step is None or self._run_from is None or step == self._run_from or self.hook_error:
            return      # set-up: the state is the previous run's last step, already seen
        self._in_hook = True
        try:
            stop = self.on_step(int(step))
        except BaseException as exc:   # KeyboardInterrupt too: raised again after the run
            self.hook_error, stop = exc, True
        finally:
            self._in_hook = False
        if stop:
            self.lmp.set_internal_variable(self.HALT, 1.0)

    def run(self, steps: int) -> None:
        """Advance ``steps`` steps, continuing the trajectory exactly (``pre no``), except
        after a restart was written: that re-sorts the atoms, so the next run sets up anew.
        The hook may end the run earlier (:attr:`step` says where it ended). A LAMMPS ERROR
        becomes :class:`LammpsError`; an error raised in the hook is raised here."""
        if self.hook_every:
            self.lmp.set_internal_variable(self.HALT, 0.0)
        self._run_from = self.step
        try:
            self.command(f"run {int(steps)} pre {'yes' if self._stale else 'no'} post no")
        finally:
            self._run_from = None
            self.runs += 1
            self.step = int(self.lmp.extract_global("ntimestep"))
        self._stale = False
        if self.hook_error is not None:
            exc, self.hook_error = self.hook_error, None
            raise exc

    def command(self, text: str) -> None:
        """One LAMMPS command, run in the working folder; its ERROR as :class:`LammpsError`."""
        cwd = os.getcwd()
        os.chdir(self.workdir)
        try:
            self.lmp.command(text)
        except Exception as exc:  # the lammps module raises plain Exception with the ERROR line
            raise LammpsError(_first_line(exc)) from None
        finally:
            os.chdir(cwd)

    def write_restart(self, path) -> None:
        """A LAMMPS restart file of the current state (it migrates and sorts the atoms,
        which invalidates the neighbour lists: the next ``run`` rebuilds them)."""
        self.command(f"write_restart {Path(path).resolve()}")
        self._stale = True

    def natoms(self) -> int:
        return int(self.lmp.get_natoms())

    def _gather(self, name: str) -> np.ndarray:
        """(N, 2) copy of a per-atom vector of every atom, ordered by atom ID, on every rank."""
        N = self.natoms()
        data = self.lmp.gather_atoms(name, 1, 3)
        return np.ctypeslib.as_array(data).reshape(N, 3)[:, :2].copy()

    def gather_scalar(self, name: str) -> np.ndarray:
        """(N,) copy of a per-atom scalar (e.g. the custom ``d_e``) of every atom, by atom ID."""
        return np.ctypeslib.as_array(self.lmp.gather_atoms(name, 1, 1)).copy()

    def positions(self) -> np.ndarray:
        """(N, 2) positions by atom ID (a copy, gathered from every rank)."""
        return self._gather("x")

    def local_positions(self) -> np.ndarray:
        """(nlocal, 3) view of this rank's positions in LAMMPS's own order: no copy, valid until the
        next ``run``. On one rank these are all the atoms, for order-free sums such as K."""
        return self.lmp.numpy.extract_atom("x", nelem=int(self.lmp.extract_setting("nlocal")), dim=3)

    def local_velocities(self) -> np.ndarray:
        """(nlocal, 3) this rank's velocities at the end of the current step, in the order of
        :meth:`local_positions`: between runs a view of LAMMPS's own array; in a hook call, where
        LAMMPS holds v^(n+1/2) and the final forces f^(n+1), a new array v^(n+1/2) + (dt/2) f^(n+1)
        / m, the very operations of fix nve's final_integrate (units lj, m = 1: setup.lmp)."""
        nlocal = int(self.lmp.extract_setting("nlocal"))
        v = self.lmp.numpy.extract_atom("v", nelem=nlocal, dim=3)
        if not self._in_hook:
            return v
        return v + self._dtfm() * self.lmp.numpy.extract_atom("f", nelem=nlocal, dim=3)

    def _dtfm(self) -> float:
        return 0.5 * float(self.lmp.extract_global("dt"))   # fix nve's dtf / m: ftm2v = 1 and m = 1

    def internal_energy(self) -> float:
        """The deck's internal energy U = c_U_sum + v_U_offset at the current step. Its equal-style
        variable ``U`` would do between runs, but inside a run (a hook call) it returns the value of
        the last thermo output; the compute, asked directly, is evaluated for this step."""
        if self._u_offset is None:
            self._u_offset = float(self.lmp.extract_variable("U_offset"))
        return float(self.lmp.extract_compute("U_sum", *self._styles)) + self._u_offset

    def ranks(self) -> int:
        return int(self.lmp.extract_setting("world_size"))

    def velocities(self) -> np.ndarray:
        """(N, 2) velocities at the end of the current step by atom ID (see :meth:`local_velocities`)."""
        v = self._gather("v")
        return v + self._dtfm() * self._gather("f") if self._in_hook else v

    def close(self) -> None:
        global _LIB
        lmp = getattr(self, "lmp", None)
        if lmp is not None:
            _LIB = lmp.lib          # for mpi_finalize, after the last instance is gone
            lmp.close()
            self.lmp = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def _first_line(exc: BaseException) -> str:
    text = str(exc).strip()
    return text.splitlines()[0] if text else type(exc).__name__
