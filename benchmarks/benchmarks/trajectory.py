"""The trajectory path: the H5MD writer with and without its flush after every frame, and K(t) from a
trajectory through MDAnalysis (``expansion ke-history``'s path) against a LAMMPS text dump's.

* ``H5mdWrite``: FRAMES frames of N atoms (the 128^2 and 256^2 lattices' sizes) written by the
  driver's writer, flushed after every frame (``flush_every`` 1, the package's setting: a killed
  run's file keeps its frames) or never (a huge ``flush_every``): the flush's cost is the ratio.
* ``KeHistory``: K(t) of a 6-frame trajectory of N atoms, H5MD or gzip text dump, as written by a
  run (made once in ``setup_cache``).
"""
from __future__ import annotations

import subprocess
import tempfile
import warnings
from pathlib import Path

import numpy as np

import expansion
from expansion.analysis.dumps import ke_history
from expansion.methods.lammps.trajectory import H5mdTrajectory

from . import support

expansion.configure()
FRAMES = 20


class H5mdWrite:
    """FRAMES frames into a fresh H5MD file, flushed after each (``flush`` True) or not."""

    params = ([16384, 65536], [True, False])
    param_names = ["atoms", "flush"]
    number, repeat, warmup_time = 1, (5, 15, 60.0), 0.0
    timeout = 300

    def setup(self, atoms, flush):
        rng = np.random.default_rng(0)
        self.x = rng.uniform(-50, 50, (atoms, 2))
        self.v = rng.normal(size=(atoms, 2))
        self.tmp = tempfile.TemporaryDirectory(prefix="expansion-bench-h5md-")
        self.count = 0
        warnings.simplefilter("ignore")

    def teardown(self, atoms, flush):
        self.tmp.cleanup()

    def time_write(self, atoms, flush):
        self.count += 1
        path = Path(self.tmp.name) / f"t{self.count}.h5md"
        with H5mdTrajectory(path, atoms, 100.0, 0.2, 6.0, flush_every=1 if flush else 10 ** 9) as w:
            for i in range(FRAMES):
                w.write(i, 0.2 * i, self.x, self.v)
        path.unlink()


class KeHistory:
    """K(t) of a 6-frame SPAM trajectory at n (h5md or lammps), by ``expansion.analysis.dumps.ke_history``;
    the run that writes it is made in ``setup``, in a temporary folder ``teardown`` removes."""

    params = ([64, 128], ["h5md", "lammps"])
    param_names = ["n", "format"]
    number, repeat, warmup_time = 1, (3, 8, 60.0), 0.0
    timeout = 900

    def setup(self, n, format):
        self.tmp = tempfile.TemporaryDirectory(prefix="expansion-bench-traj-")
        L = 1.9 * n
        run = Path(self.tmp.name) / "run"
        r = subprocess.run(support.run_cmd("spam", n, 0.25 * L, str(run), "--dump-every", repr(0.05 * L),
                                           "--dump-format", format), capture_output=True, text=True)
        if r.returncode != 0:
            raise RuntimeError(r.stderr.strip()[-300:])
        self.path = run / ("traj.h5md" if format == "h5md" else "traj.lammpsdump.gz")
        ke_history(self.path, 0.2, 6.0)   # the K deposit's kernel, loaded

    def teardown(self, n, format):
        self.tmp.cleanup()

    def time_ke_history(self, n, format):
        ke_history(self.path, 0.2, 6.0)
