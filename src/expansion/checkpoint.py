"""Checkpoints of a running grid method, for resuming after an interruption.

A checkpoint is one ``.npz`` beside the results folder
(``.<name>.checkpoint.npz``), written atomically at the scene's
``checkpoint_every`` (time units, at sample times): the solver state, the
loop's counters and the history so far, plus a key (method, n, parameters,
scene) that a resume must match. The grid loop is deterministic, so a resumed
run continues bit for bit; the file is removed once the run has finished.
"""
from __future__ import annotations

import json
import os
import tempfile
from pathlib import Path

import numpy as np


class Checkpoint:
    def __init__(self, path: str | os.PathLike, key: dict):
        self.path = Path(path)
        self.key = json.dumps(key, sort_keys=True, default=str)

    def save(self, state, loop: dict, cols: dict, snaps: dict) -> None:
        arrays = {"key": np.array(self.key), "loop": np.array(json.dumps(loop))}
        if isinstance(state, dict):
            arrays.update({f"state:{k}": v for k, v in state.items()})
        else:
            arrays["state"] = np.asarray(state)
        arrays.update({f"col:{k}": np.asarray(v, dtype=float) for k, v in cols.items()})
        arrays.update({f"snap:{k}": v for k, v in snaps.items()})
        fd, tmp = tempfile.mkstemp(dir=self.path.parent, prefix=self.path.name, suffix=".tmp")
        try:
            with os.fdopen(fd, "wb") as f:
                np.savez(f, **arrays)
            os.replace(tmp, self.path)
        except BaseException:
            if os.path.exists(tmp):
                os.unlink(tmp)
            raise

    def load(self):
        """(state, loop, cols, snaps) from a matching checkpoint, or None."""
        if not self.path.exists():
            return None
        with np.load(self.path) as z:
            if str(z["key"]) != self.key:
                raise ValueError(f"checkpoint {self.path} is of another run (method, size, parameters or scene); "
                                 "remove it or run without --resume")
            loop = json.loads(str(z["loop"]))
            if "state" in z.files:
                state = z["state"]
            else:
                state = {k.split(":", 1)[1]: z[k] for k in z.files if k.startswith("state:")}
            cols = {k.split(":", 1)[1]: list(z[k]) for k in z.files if k.startswith("col:")}
            snaps = {k.split(":", 1)[1]: z[k] for k in z.files if k.startswith("snap:")}
        return state, loop, cols, snaps

    def clear(self) -> None:
        if self.path.exists():
            self.path.unlink()
