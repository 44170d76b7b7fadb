#!/usr/bin/env python
"""K(t) from a trajectory, through MDAnalysis: a results folder of `expansion run --dump-every`, its
traj.h5md, or a dump that plain `lmp -in lammps_inputs/in.spam -var dump_every DT` wrote.

    python analysis/ke_history.py results/table1/spam-n64-h5md1.2   (a run with --dump-every)
    python analysis/ke_history.py spam-n32.lammpsdump.gz            (a dump of plain lmp)

From a results folder: the run's dt, h and L come from its summary.json, K(t) goes to
RUN_DIR/ke_history.csv and is compared with the in-situ history.csv at the shared times. From a
dump alone: L and N come from the dump, dt and h from DUMP.info, which the decks write beside
their dump (or from --dt and --h; a dump with neither is refused: its frames hold steps, not
times), K(t) goes to DUMP.ke_history.csv beside it (or --out). A truncated or corrupt dump: one
line naming the first bad frame, the frames before it kept and written, exit code 2.
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from expansion.analysis.dumps import DumpError, dump_of, ke_history
from expansion.core import folders
from expansion.core.problem import H
from expansion.core.record import Record

HEADER = "t,K,K_particles"


def _inputs(args):
    """(dump path, dt, h, L or None, run folder or None, output csv)."""
    src = Path(args.source)
    if not src.exists():
        raise DumpError(f"no such file or folder: {src}")
    if src.is_dir():
        try:
            meta = json.loads((src / "summary.json").read_text())
        except (OSError, ValueError) as exc:
            raise DumpError(f"cannot read {src / 'summary.json'}: {exc}") from None
        h = (meta.get("problem_settings") or {}).get("h", H)
        return dump_of(src), args.dt or meta["dt"], args.h or h, meta.get("L"), src, Path(args.out or src / "ke_history.csv")
    out = Path(args.out) if args.out else src.with_name(src.name.split(".")[0] + ".ke_history.csv")
    if src.suffix == ".h5md":   # dt, h and L are in the file
        return src, args.dt, args.h, None, None, out
    info = _info(src)
    dt = args.dt or info.get("dt")
    if dt is None:
        raise DumpError(f"no time step for {src}: its frames hold steps, not times, and there is no "
                        f"{src.name}.info beside it (the decks write one); give the run's --dt")
    return src, dt, args.h or info.get("h", H), None, None, out


def _info(dump: Path) -> dict:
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


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("source", help="a results folder (summary.json and traj.h5md or traj.lammpsdump.gz), an H5MD "
                    "file or a dump file")
    ap.add_argument("--dt", type=float, default=None, help="time step of the run [the run's summary.json, or DUMP.info beside a dump]")
    ap.add_argument("--h", type=float, default=None, help=f"Lucy range [the run's, or DUMP.info's; else {H:g}]")
    ap.add_argument("--out", default=None, help="CSV to write [RUN_DIR/ke_history.csv or DUMP.ke_history.csv]")
    ap.add_argument("--workers", type=int, default=1, help="MDAnalysis parallel workers (multiprocessing) [1]")
    args = ap.parse_args(argv)
    code = 0
    try:
        dump, dt, h, L, run, out = _inputs(args)
        backend = "serial" if args.workers <= 1 else "multiprocessing"
        res = ke_history(dump, dt, h, L=L, backend=backend, n_workers=args.workers if args.workers > 1 else None)
    except DumpError as exc:
        print(f"ke_history: error: {exc}", file=sys.stderr)
        if exc.results is None or len(exc.results.t) == 0:
            return 2
        res, code = exc.results, 2
    if out.exists() and out.read_text(errors="replace").split("\n", 1)[0] != HEADER:
        print(f"ke_history: error: refusing to replace {out}: it is not a K(t) file this script wrote", file=sys.stderr)
        return 2
    rec = Record({"t": res.t, "K": res.K, "K_particles": res.K_particles},
                 {"source": str(dump), "frames": len(res.t), "precision": res.precision})
    rec.save_history(out)
    if run is not None:
        folders.add_to_marker(run, out.name)
    line = f"{len(res.t)} frames ({res.precision} precision{'' if dt is None else f', dt = {dt:g}'}" \
           f"{'' if h is None else f', h = {h:g}'}) -> {out}"
    if run is not None and (run / "history.csv").exists():
        insitu = Record.load(run)
        common, i, j = np.intersect1d(np.round(insitu.t, 9), np.round(res.t, 9), return_indices=True)
        if len(common):
            d = np.max(np.abs(insitu["K"][i] - res.K[j])) / np.max(np.abs(insitu["K"]))
            line += f"; against the in-situ history at {len(common)} shared times: max |dK| / K_max = {d:.2e}"
    print(line)
    return code


if __name__ == "__main__":
    sys.exit(main())
