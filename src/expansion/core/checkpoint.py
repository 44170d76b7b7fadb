"""Checkpoints of a running grid method, for resuming after an interruption.

A checkpoint is one ``.npz`` beside the results folder
(``.<name>.checkpoint.npz``), written atomically at the scene's
``checkpoint_every`` (time units, at sample times): the solver state, the
loop's counters and the history so far, plus a key (method, n, parameters,
scene) that a resume must match. The grid loop is deterministic, so a resumed
grid run continues bit for bit. The particle methods add a LAMMPS restart
file (``.<name>.checkpoint.restart``, per-atom state included); LAMMPS
rebuilds its neighbour lists after reading it, so their resumed trajectory
agrees to round-off, not bit for bit. The files are removed once the run has
finished.
"""
from __future__ import annotations

import json
import os
import signal
from pathlib import Path

import numpy as np

from expansion.core.errors import InputError
from expansion.core.record import atomic_write, snapshot_arrays, snapshots_of


class Checkpoint:
    """The checkpoint at ``path`` of the run described by ``key``. Under mpirun every rank holds one
    (they share the LAMMPS restart, which LAMMPS writes collectively); only the ``writer`` writes or
    removes files."""

    def __init__(self, path: str | os.PathLike, key: dict, writer: bool = True):
        self.path = Path(path).absolute()
        self.key = json.dumps(key, sort_keys=True, default=str)
        self.writer = writer

    def _restarts(self):
        return sorted(self.path.parent.glob(self.path.stem + ".*.restart"))

    def restart_path(self, loop: dict) -> Path:
        """The LAMMPS restart file of the checkpoint whose loop state is ``loop``."""
        return self.path.with_name(f"{self.path.stem}.{loop['step']}.restart")

    def save(self, state, loop: dict, cols: dict, snaps: dict, write_restart=None) -> None:
        """Write the checkpoint. ``write_restart(path)``, if given, first writes the
        LAMMPS restart file, named by the step, so that the .npz (replaced last)
        always names a complete restart of its own step; older ones go after."""
        keep = None
        if write_restart is not None:
            keep = self.restart_path(loop)
            tmp = keep.with_name(keep.name + ".tmp")
            write_restart(tmp)            # collective: every rank calls it, rank 0 writes
            if self.writer:
                os.replace(tmp, keep)
        if not self.writer:
            return
        arrays = {"key": np.array(self.key), "loop": np.array(json.dumps(loop))}
        if isinstance(state, dict):
            arrays.update({f"state:{k}": v for k, v in state.items()})
        else:
            arrays["state"] = np.asarray(state)
        arrays.update({f"col:{k}": np.asarray(v, dtype=float) for k, v in cols.items()})
        arrays.update({f"snap:{k}": v for k, v in snapshot_arrays(snaps).items()} if snaps else {})
        atomic_write(self.path, lambda f: np.savez(f, **arrays), binary=True)
        for old in self._restarts():
            if old != keep:
                old.unlink()
        _fault_after_save()


    def load(self):
        """(state, loop, cols, snaps) from a matching checkpoint, or None."""
        if not self.path.exists():
            return None
        with np.load(self.path) as z:
            if str(z["key"]) != self.key:
                raise InputError(f"checkpoint {self.path} is of another run (method, size, parameters or scene); "
                                 "remove it or run without --resume")
            loop = json.loads(str(z["loop"]))
            if "state" in z.files:
                state = z["state"]
            else:
                state = {k.split(":", 1)[1]: z[k] for k in z.files if k.startswith("state:")}
            cols = {k.split(":", 1)[1]: list(z[k]) for k in z.files if k.startswith("col:")}
            snaps = snapshots_of({k.split(":", 1)[1]: z[k] for k in z.files if k.startswith("snap:")})
        return state, loop, cols, snaps

    def clear(self) -> None:
        if not self.writer:
            return
        for p in [self.path] + self._restarts():
            if p.exists():
                p.unlink()


FAULT_ENV = "EXPANSION_FAULT_AFTER_CHECKPOINT"


def _fault_after_save() -> None:
    """A deterministic fault for the kill-and-resume tests: with ``$EXPANSION_FAULT_AFTER_CHECKPOINT``
    set to ``kill`` or ``interrupt`` the process SIGKILLs itself, or sends itself SIGINT, right after
    its first checkpoint is whole on disk (tests used to poll for the file and race the run's end)."""
    what = os.environ.get(FAULT_ENV)
    if what == "kill":
        os.kill(os.getpid(), signal.SIGKILL)
    elif what == "interrupt":
        os.environ.pop(FAULT_ENV)          # once: the resumed run (a new process) is told afresh
        os.kill(os.getpid(), signal.SIGINT)
