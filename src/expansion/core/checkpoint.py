"""Checkpoints of a running grid method, for resuming after an interruption.

A checkpoint is one ``.npz`` beside the results folder
(``.<name>.checkpoint.npz``), written atomically at the scene's
``checkpoint_every`` (time units, at sample times): the solver state, the
loop's counters and the history so far, plus a key (method, n, parameters,
scene) that a resume must match. The state is stored as it is where it is an
array or a dict of numeric arrays and numbers (every built-in grid method's);
any other state (a plugin's dataclass, a tuple, nested dicts) is pickled whole,
and read back only from a checkpoint whose key matches. A state that cannot be
pickled is refused at the first checkpoint, in one line (ContractError). The grid loop is deterministic, so a resumed
grid run continues bit for bit. The particle methods add a LAMMPS restart
file (``.<name>.checkpoint.restart``, per-atom state included); LAMMPS
rebuilds its neighbour lists after reading it, so their resumed trajectory
agrees to round-off, not bit for bit. The files are removed once the run has
finished.
"""
from __future__ import annotations

import json
import os
import pickle
import signal
from pathlib import Path

import numpy as np

from expansion.core.errors import ContractError, InputError
from expansion.core.record import atomic_write, snapshot_arrays, snapshots_of


UNSAVED = ".run.checkpoint.npz"   # an unsaved run's, in its working folder


def beside(out: str | os.PathLike) -> Path:
    """The checkpoint of the run whose results folder is ``out``: ``.<name>.checkpoint.npz`` beside it
    (the one place that names it; the LAMMPS restarts and the trajectory take its stem)."""
    out = Path(out)
    return out.parent / f".{out.name}.checkpoint.npz"


CODE = ("code", "plugin")   # the key's entries that name the code, not the run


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

    @property
    def trajectory(self) -> Path:
        """The H5MD trajectory of a checkpointed run while it runs (``.<name>.checkpoint.h5md``): kept
        with the checkpoint, so that ``--resume`` continues it."""
        return self.path.with_suffix(".h5md")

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
        arrays.update(_state_arrays(state))
        arrays.update({f"col:{k}": np.asarray(v, dtype=float) for k, v in cols.items()})
        arrays.update({f"snap:{k}": v for k, v in snapshot_arrays(snaps).items()} if snaps else {})
        atomic_write(self.path, lambda f: np.savez(f, **arrays), binary=True)
        for old in self._restarts():
            if old != keep:
                old.unlink()
        _fault_after_save()


    def peek(self) -> dict | None:
        """The loop counters (time, steps) of a matching checkpoint, without reading its state; None
        if there is none."""
        if not self.path.exists():
            return None
        with np.load(self.path) as z:
            self._check_key(z)
            return json.loads(str(z["loop"]))

    def _check_key(self, z) -> None:
        stored = str(z["key"])
        if stored == self.key:
            return
        try:
            theirs = json.loads(stored)
        except ValueError:
            theirs = {}
        ours = json.loads(self.key)
        same_run = {k: v for k, v in theirs.items() if k not in CODE} == {k: v for k, v in ours.items() if k not in CODE}
        if same_run:
            raise InputError(f"checkpoint {self.path} was written by other code (the package's run sources or the "
                             "plugin changed since): a run continues only on the code it started with; run without "
                             "--resume to start from t = 0")
        raise InputError(f"checkpoint {self.path} is of another run (method, size, parameters or scene); "
                         "remove it or run without --resume")

    def load(self):
        """(state, loop, cols, snaps) from a matching checkpoint, or None."""
        if not self.path.exists():
            return None
        with np.load(self.path) as z:
            self._check_key(z)
            loop = json.loads(str(z["loop"]))
            if "state" in z.files:
                state = z["state"]
            elif "state_pickle" in z.files:   # the key matched: this program wrote it for this run
                state = pickle.loads(z["state_pickle"].tobytes())
            else:
                state = {k.split(":", 1)[1]: z[k] for k in z.files if k.startswith("state:")}
            cols = {k.split(":", 1)[1]: list(z[k]) for k in z.files if k.startswith("col:")}
            snaps = snapshots_of({k.split(":", 1)[1]: z[k] for k in z.files if k.startswith("snap:")})
        return state, loop, cols, snaps

    def clear(self) -> None:
        if not self.writer:
            return
        for p in [self.path, self.trajectory] + self._restarts():
            if p.exists():
                p.unlink()


def _numeric(v) -> bool:
    a = np.asarray(v)
    return a.dtype.kind in "biufc"


def _state_arrays(state) -> dict:
    """The .npz entries of a solver state: an array as ``state``, a dict of numeric arrays and
    numbers as ``state:<key>``, anything else pickled whole as ``state_pickle`` (bytes)."""
    if isinstance(state, np.ndarray) and _numeric(state):
        return {"state": state}
    if isinstance(state, dict) and all(isinstance(k, str) and _numeric(v) for k, v in state.items()):
        return {f"state:{k}": np.asarray(v) for k, v in state.items()}
    try:
        blob = pickle.dumps(state, protocol=pickle.HIGHEST_PROTOCOL)
    except Exception as exc:
        raise ContractError(f"the solver's state (a {type(state).__name__}) cannot be checkpointed: it cannot be "
                            f"pickled ({type(exc).__name__}: {exc}); keep arrays, numbers or picklable objects in "
                            "it, or run without --checkpoint-every") from None
    return {"state_pickle": np.frombuffer(blob, dtype=np.uint8)}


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
