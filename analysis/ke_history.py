#!/usr/bin/env python
"""K(t) from a trajectory, through MDAnalysis: the installed `expansion ke-history`, for those who
run the repository's scripts (this file is a thin wrapper of it; `expansion ke-history --help`).

    python analysis/ke_history.py results/table1/spam-n64-h5md1.2   (a run with --dump-every)
    python analysis/ke_history.py spam-n32.lammpsdump.gz            (a dump of plain lmp)
"""
import sys

from expansion.cli import main

if __name__ == "__main__":
    sys.exit(main(["ke-history", *sys.argv[1:]]))
