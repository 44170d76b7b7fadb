"""`expansion bench --part cluster`: Table I's sweep on the local process pool, on a Dask LocalCluster
and on a two-worker Dask cluster on 127.0.0.1, back to back on this machine, each from nothing in a
temporary folder of its own; wall times, and whether the rows agree in every digit."""
from __future__ import annotations

import contextlib
import csv
import json
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

BIN = Path(sys.executable).parent
WAYS = ("process pool (--jobs 2)", "Dask LocalCluster (--scheduler local)", "two dask worker processes (--scheduler tcp://...)")


@contextlib.contextmanager
def localhost_cluster(folder: Path, workers: int = 2, nanny: bool = False):
    """``dask scheduler`` and ``workers`` one-thread ``dask worker`` processes on 127.0.0.1, their log
    in ``folder``; yields (address, [Popen]); every process is ended by its PID afterwards."""
    folder = Path(folder)
    procs = []
    sched_file = folder / "scheduler.json"
    log = open(folder / "cluster.log", "w")
    try:
        procs.append(subprocess.Popen([str(BIN / "dask"), "scheduler", "--host", "127.0.0.1", "--port", "0",
                                       "--no-dashboard", "--scheduler-file", str(sched_file)],
                                      stdout=log, stderr=subprocess.STDOUT, cwd=folder))
        deadline = time.monotonic() + 60
        while not sched_file.exists() and time.monotonic() < deadline and procs[0].poll() is None:
            time.sleep(0.2)
        address = json.loads(sched_file.read_text())["address"]
        for _ in range(workers):
            procs.append(subprocess.Popen([str(BIN / "dask"), "worker", address, "--host", "127.0.0.1", "--nworkers", "1",
                                           "--nthreads", "1", "--no-dashboard"] + ([] if nanny else ["--no-nanny"]),
                                          stdout=log, stderr=subprocess.STDOUT, cwd=folder))
        yield address, procs
    finally:
        for p in procs:
            if p.poll() is None:
                os.kill(p.pid, signal.SIGTERM)
        for p in procs:
            try:
                p.wait(timeout=5)
            except subprocess.TimeoutExpired:
                os.kill(p.pid, signal.SIGKILL)
                p.wait()
        log.close()


def table_rows(root: Path) -> list[dict]:
    """table1.csv's rows without their wall times."""
    with open(Path(root) / "table1.csv") as f:
        return [{k: v for k, v in r.items() if k != "wall_s"} for r in csv.DictReader(f)]


def _table(args: list[str], root: Path, cwd: Path) -> float:
    start = time.perf_counter()
    done = subprocess.run([str(BIN / "expansion"), "table1", "--root", str(root), *args], capture_output=True,
                          text=True, cwd=cwd)
    wall = time.perf_counter() - start
    if done.returncode != 0:
        raise RuntimeError(f"table1 {' '.join(args)}: exit {done.returncode}: {done.stderr.strip()[-300:]}")
    return wall


def measure(quick: bool = True, repeat: int | None = None, out=print) -> dict:
    """Each way ``repeat`` times (default: 3 for --quick, 1 for the full table), in turn, each from
    nothing; the wall times, their medians and ratios to the process pool, and whether every way's
    rows equal the process pool's (all digits but the wall times)."""
    repeat = repeat or (3 if quick else 1)
    args = ["--quick"] if quick else []
    walls = {w: [] for w in WAYS}
    same = {w: True for w in WAYS}
    with tempfile.TemporaryDirectory(prefix="expansion-cluster-") as d:
        d = Path(d)
        with localhost_cluster(d) as (address, _):
            flags = {WAYS[0]: ["--jobs", "2"], WAYS[1]: ["--scheduler", "local", "--jobs", "2"],
                     WAYS[2]: ["--scheduler", address]}
            for i in range(repeat):
                base = None
                for way in WAYS:
                    root = d / f"r{i}-{WAYS.index(way)}"
                    walls[way].append(_table(args + flags[way], root, d))
                    rows = table_rows(root)
                    base = rows if base is None else base
                    same[way] = same[way] and rows == base
                    out(f"cluster: table1{' --quick' if quick else ''} {way}: {walls[way][-1]:.1f} s")
    med = {w: sorted(v)[len(v) // 2] for w, v in walls.items()}
    return dict(table="quick" if quick else "full", rows=len(base), repeat=repeat,
                ways=[dict(way=w, walls=walls[w], median_s=med[w], ratio=med[w] / med[WAYS[0]], rows_identical=same[w])
                      for w in WAYS])
