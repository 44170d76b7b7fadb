"""Table I's quick rows run by the process pool, by a Dask LocalCluster and by two ``dask worker``
processes on 127.0.0.1, each from nothing in a temporary folder: the cluster's overhead. Long (a
minute a run): one repeat."""
from __future__ import annotations

import contextlib
import json
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

BIN = Path(sys.executable).parent
WAYS = {"pool": ["--jobs", "2"], "local": ["--scheduler", "local", "--jobs", "2"], "workers": None}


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


class Table1Quick:
    """``expansion table1 --quick`` from nothing, the rows run the ``way`` way."""

    params = [list(WAYS)]
    param_names = ["way"]
    number, repeat, warmup_time = 1, 1, 0.0
    timeout = 1800

    def setup(self, way):
        self.tmp = tempfile.TemporaryDirectory(prefix="expansion-bench-cluster-")
        self.count = 0
        self.cluster = None
        if way == "workers":
            self.cluster = localhost_cluster(Path(self.tmp.name))
            self.address, _ = self.cluster.__enter__()

    def teardown(self, way):
        if self.cluster is not None:
            self.cluster.__exit__(None, None, None)
        self.tmp.cleanup()

    def time_table1_quick(self, way):
        self.count += 1
        flags = WAYS[way] or ["--scheduler", self.address]
        root = Path(self.tmp.name) / f"r{self.count}"
        done = subprocess.run([str(BIN / "expansion"), "table1", "--quick", "--root", str(root), *flags],
                              capture_output=True, text=True, cwd=self.tmp.name)
        if done.returncode != 0:
            raise RuntimeError(done.stderr.strip()[-300:])
