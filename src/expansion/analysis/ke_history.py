"""``expansion ke-history``: K(t) from a trajectory, through MDAnalysis.

The source is a results folder of ``expansion run --dump-every`` (its ``traj.h5md`` or
``traj.lammpsdump.gz``), an H5MD file the driver wrote, or a dump that plain ``lmp -in
lammps_inputs/in.spam -var dump_every DT`` wrote. From a results folder the run's dt, h and L come
from its ``summary.json``, K(t) goes to ``RUN_DIR/ke_history.csv`` (added to the folder's marker)
and is compared with the in-situ ``history.csv`` at the shared times. From an H5MD file, dt, h and
L are in the file. From a dump alone, L and N come from the dump, dt and h from ``DUMP.info``, which
the decks write beside their dump (or from ``--dt`` and ``--h``; a dump with neither is refused: its
frames hold steps, not times); K(t) goes to ``DUMP.ke_history.csv`` beside it (or ``--out``).

A truncated or corrupt trajectory (its writer killed): one line naming the first bad frame, the
frames before it kept and written, exit code 2. ``analysis/ke_history.py`` at the top of the
repository is a thin wrapper of this command.
"""
from __future__ import annotations

import json
import logging
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from expansion.analysis.dumps import DumpError, dump_of, ke_history
from expansion.core import folders
from expansion.core.problem import H
from expansion.core.record import Record

log = logging.getLogger(__name__)

HEADER = "t,K,K_particles"


@dataclass(frozen=True)
class Inputs:
    dump: Path
    dt: float | None
    h: float | None
    L: float | None
    run: Path | None      # the results folder, when the source is one
    out: Path


def inputs(source, dt=None, h=None, out=None) -> Inputs:
    """What to read and where to write, from the source and the user's overrides (DumpError if the
    source cannot be read)."""
    src = Path(source)
    if not src.exists():
        raise DumpError(f"no such file or folder: {src}")
    if src.is_dir():
        try:
            meta = json.loads((src / "summary.json").read_text())
        except (OSError, ValueError) as exc:
            raise DumpError(f"cannot read {src / 'summary.json'}: {exc}") from None
        h_run = (meta.get("problem_settings") or {}).get("h", H)
        return Inputs(dump_of(src), dt or meta["dt"], h or h_run, meta.get("L"), src, Path(out or src / "ke_history.csv"))
    target = Path(out) if out else src.with_name(src.name.split(".")[0] + ".ke_history.csv")
    if src.suffix == ".h5md":   # dt, h and L are in the file
        return Inputs(src, dt, h, None, None, target)
    info = dump_info(src)
    dt = dt or info.get("dt")
    if dt is None:
        raise DumpError(f"no time step for {src}: its frames hold steps, not times, and there is no "
                        f"{src.name}.info beside it (the decks write one); give the run's --dt")
    return Inputs(src, dt, h or info.get("h", H), None, None, target)


def dump_info(dump: Path) -> dict:
    """dt and h from DUMP.info (lines 'dt 0.2', 'h 6'), {} if there is none."""
    try:
        lines = (dump.parent / (dump.name + ".info")).read_text().splitlines()
    except OSError:
        return {}
    out = {}
    for line in lines:
        parts = line.split()
        if len(parts) == 2 and parts[0] in ("dt", "h"):
            try:
                out[parts[0]] = float(parts[1])
            except ValueError:
                raise DumpError(f"{dump.name}.info: {parts[0]} is not a number: {parts[1]!r}") from None
    return out


def run(source, dt=None, h=None, out=None, workers: int = 1) -> tuple[int, str | None]:
    """The command: K(t) of ``source`` into its CSV; returns the exit code (0, or 2 for a source
    that cannot be read, or was read only up to a damaged frame: the frames before it are written)
    and the result's line (None if nothing was written); what went wrong is logged as an error."""
    code = 0
    try:
        io = inputs(source, dt, h, out)
        backend = "serial" if workers <= 1 else "multiprocessing"
        res = ke_history(io.dump, io.dt, io.h, L=io.L, backend=backend, n_workers=workers if workers > 1 else None)
    except DumpError as exc:
        log.error(str(exc))
        if exc.results is None or len(exc.results.t) == 0:
            return 2, None
        res, code = exc.results, 2
    if io.out.exists() and io.out.read_text(errors="replace").split("\n", 1)[0] != HEADER:
        log.error(f"refusing to replace {io.out}: it is not a K(t) file expansion wrote")
        return 2, None
    rec = Record({"t": res.t, "K": res.K, "K_particles": res.K_particles},
                 {"source": str(io.dump), "frames": len(res.t), "precision": res.precision})
    rec.save_history(io.out)
    if io.run is not None:
        folders.add_to_marker(io.run, io.out.name)
    line = f"{len(res.t)} frames ({res.precision} precision{'' if io.dt is None else f', dt = {io.dt:g}'}" \
           f"{'' if io.h is None else f', h = {io.h:g}'}) -> {io.out}"
    if io.run is not None and (io.run / "history.csv").exists():
        insitu = Record.load(io.run)
        common, i, j = np.intersect1d(np.round(insitu.t, 9), np.round(res.t, 9), return_indices=True)
        if len(common):
            d = np.max(np.abs(insitu["K"][i] - res.K[j])) / np.max(np.abs(insitu["K"]))
            line += f"; against the in-situ history at {len(common)} shared times: max |dK| / K_max = {d:.2e}"
    return code, line
