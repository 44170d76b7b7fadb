"""What the benchmarks share: the executables, the child processes' environments, the commands."""
from __future__ import annotations

import os
import shutil
import subprocess
import sys
import time

from expansion.core import resources, runtime

SPIN = "10000"   # GOMP_SPINCOUNT of a spinning side (docs/decisions.md, Threads)


def exe(name: str) -> str:
    found = shutil.which(name, path=os.path.dirname(sys.executable)) or shutil.which(name)
    if not found:
        raise FileNotFoundError(f"{name} is not on the venv's path")
    return found


def child_env(threads: int) -> dict:
    """A child's environment: the user's (plain ``lmp`` on libgomp's defaults, not on the settings
    ``configure()`` gave this process) with ``threads`` OpenMP threads."""
    return dict(runtime.user_environ(), OMP_NUM_THREADS=str(max(1, threads)))


def spin_env(threads: int) -> dict:
    """:func:`child_env` with idle OpenMP threads spinning ``SPIN`` turns before they sleep."""
    env = dict(child_env(threads), GOMP_SPINCOUNT=SPIN)
    env.pop("OMP_WAIT_POLICY", None)
    return env


def lmp_cmd(n: int, t_end: float, dt: float, threads: int, folder: str, *variables) -> list[str]:
    """Plain ``lmp`` on the SPAM deck; ``variables``: more ``-var NAME VALUE`` pairs."""
    decks = resources.decks()
    extra = [a for name, value in zip(variables[::2], variables[1::2]) for a in ("-var", name, str(value))]
    return [exe("lmp"), "-in", str(decks / "in.spam"), "-var", "decks", str(decks), "-var", "n", str(n),
            "-var", "t_end", repr(t_end), "-var", "dt", repr(dt), "-var", "threads", str(threads), *extra,
            "-var", "table_file", f"{folder}/lucy.table", "-log", f"{folder}/log.lammps", "-screen", "none"]


def run_cmd(method: str, n: int, t_end: float, out: str, *flags) -> list[str]:
    """``expansion run`` into the new folder ``out`` (a benchmark's temporary folder holds them all)."""
    return [exe("expansion"), "run", method, "--n", str(n), "--t-end", repr(t_end), "--quiet", "--out", out, *flags]


def timed(cmd: list[str], cwd: str, env: dict | None = None) -> float:
    """Seconds of a whole process, start to exit; RuntimeError if it fails."""
    t0 = time.perf_counter()
    r = subprocess.run(cmd, cwd=cwd, env=env, capture_output=True, text=True)
    wall = time.perf_counter() - t0
    if r.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd[:4])} ... failed ({r.returncode}): {r.stderr.strip()[-300:]}")
    return wall


def median_and_quartiles(values: list[float]) -> tuple[float, float, float]:
    import statistics
    if len(values) == 1:
        return values[0], values[0], values[0]
    q = statistics.quantiles(values, n=4)
    return statistics.median(values), q[0], q[2]
