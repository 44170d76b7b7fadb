"""The layout of the driver's H5MD trajectory that both its writer
(:mod:`expansion.methods.lammps.trajectory`) and its reader (:mod:`expansion.analysis.dumps`) rely on.

Beyond H5MD's own groups (``particles/trajectory``, ``observables``: MDAnalysis's H5MD writer and
reader), the file has an ``expansion`` group: attributes ``dt``, ``h``, ``L`` (double precision)
and ``format``, and the dataset ``complete``, one int8 per frame, 1 once the frame was written
whole (its fill value 0 marks a frame a killed writer left half-written).
"""
from __future__ import annotations

import numpy as np

FORMAT = "expansion.h5md/2"   # /1 had no ``complete`` dataset: every frame of it counts as whole
POSITIONS = "particles/trajectory/position/value"


def complete_frames(f) -> int:
    """The frames of an open H5MD file (an h5py File) written whole: the leading frames
    ``expansion/complete`` marks (every frame of a file without it)."""
    frames = f[POSITIONS].shape[0] if POSITIONS in f else 0
    mark = f.get("expansion/complete")
    if mark is None:
        return frames
    flags = np.asarray(mark[:min(len(mark), frames)])
    bad = np.nonzero(flags != 1)[0]
    return int(bad[0]) if len(bad) else int(len(flags))
