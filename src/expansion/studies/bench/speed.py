"""Whole-process speed, as a user meets it (``expansion bench --part speed`` and ``--part busy``).

* ``spam_vs_lmp``: ``lmp -in lammps_inputs/in.spam`` (the deck builds its own lattice) against
  ``expansion run spam`` on the same deck, dt, threads and pair style, each a fresh process timed
  from start to exit, to t = 190 n/128 (t/L = 0.78); atom-steps per second of each and their ratio.
  Neither writes Lucy's table in a timed run: an untimed ``lmp`` set-up (no steps) writes it into
  the temporary folder first, where the timed ones find it, as the driver finds its cached one
  (``methods/lammps/tables.py``).
* ``spam_m_vs_spam``: ``expansion run spam_m`` against ``expansion run spam``, whole process, wall
  time per step, warm (the numba cache filled), three alternating pairs, the best of each.
* ``cold_start``: a first run with an empty numba cache against the next one.
* ``skin_scan``: the neighbour skin, for SPAM (plain ``lmp``) and SPAM_M.
* ``busy``: SPAM and SPAM_M at n = 64 on 1 and 2 threads, OpenMP's wait policy (the package's
  passive, or active: libgomp's, used by LAMMPS's OpenMP styles and by numba's ``omp`` layer if
  chosen) and numba's threading layer (the package's ``workqueue``, or ``omp``), alone and beside
  a competing CPU-bound process (a busy loop in a subprocess, killed after each run), each the
  median of three: how a run degrades on a busy two-core machine.

Speeds are printed and stored, never asserted; each ratio compares figures measured in the same run.
Beside the ratio of the bests, the alternating pairs give a ratio each (:func:`pairwise`): their
median and range say how far one run's ratio can be trusted on a machine whose speed drifts.
"""
from __future__ import annotations

import itertools
import json
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import expansion.api as api
from expansion.core import resources, runtime
from expansion.core.problem import Problem
from expansion.core.scene import Scene
from expansion.methods.lammps.sampling import sample_steps

BUSY = "import time\nend = time.time() + {seconds}\nx = 0\nwhile time.time() < end:\n    x += 1\n"


def _exe(name: str) -> str:
    found = shutil.which(name, path=os.path.dirname(sys.executable)) or shutil.which(name)
    if not found:
        raise FileNotFoundError(f"{name} is not on the venv's path")
    return found


def timed(cmd: list[str], cwd: str, env: dict | None = None) -> float:
    t0 = time.perf_counter()
    r = subprocess.run(cmd, cwd=cwd, env=env, capture_output=True, text=True)
    wall = time.perf_counter() - t0
    if r.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd[:4])} ... failed ({r.returncode}): {r.stderr.strip()[-300:]}")
    return wall


def pairwise(base: list[float], other: list[float]) -> dict:
    """The ratios other[k] / base[k] of the alternating repeats: their median, least and largest."""
    ratios = [b / a for a, b in zip(base, other)]
    return dict(pair_ratio_median=statistics.median(ratios), pair_ratio_min=min(ratios), pair_ratio_max=max(ratios))


def _range(pairs: dict) -> list[float]:
    return [pairs["pair_ratio_min"], pairs["pair_ratio_max"]]


def pair_text(row: dict) -> str:
    """A row's pairs as 'median (least-largest)'; '-' for a row from before they were stored."""
    if "pair_ratio_median" not in row:
        return "-"
    return f"{row['pair_ratio_median']:.2f} ({row['pair_ratio_min']:.2f}-{row['pair_ratio_max']:.2f})"


def lmp_cmd(n: int, t_end: float, dt: float, threads: int, folder: str, *variables) -> list[str]:
    """Plain ``lmp`` on the SPAM deck; ``variables``: more ``-var NAME VALUE`` pairs (NAME, VALUE, ...)."""
    extra = [a for name, value in zip(variables[::2], variables[1::2]) for a in ("-var", name, str(value))]
    return [_exe("lmp"), "-in", str(resources.decks() / "in.spam"), "-var", "decks", str(resources.decks()), "-var", "n", str(n),
            "-var", "t_end", repr(t_end), "-var", "dt", repr(dt), "-var", "threads", str(threads), *extra,
            "-var", "table_file", f"{folder}/lucy.table", "-log", f"{folder}/log.lammps", "-screen", "none"]


_RUNS = itertools.count()   # numbers the results folders of the timed runs: each run writes a new one


def run_cmd(method: str, n: int, t_end: float, folder: str, *flags, name: str | None = None) -> list[str]:
    """``expansion run`` into the new folder ``folder/NAME`` (default ``METHOD-n-K``, K counting this
    process's runs): no timed run replaces, and no bench deletes, an earlier run's folder; the
    benches' TemporaryDirectory goes with all of them."""
    return [_exe("expansion"), "run", method, "--n", str(n), "--t-end", repr(t_end), "--quiet",
            "--out", f"{folder}/{name or f'{method}-{n}-{next(_RUNS)}'}", *flags]


NO_K = ("import expansion\nfrom expansion.core.scene import Scene\n"
        "expansion.run('spam', {n}, scene=Scene.table1().with_(t_end={t_end!r}, quantities=('energy',)), out={out!r}, "
        "dt={dt!r}, threads={threads})\n")


def no_k_cmd(n: int, t_end: float, dt: float, threads: int, folder: str) -> list[str]:
    """``expansion run spam`` as it is, but for a scene of the energy alone: no K samples (the guard's
    energy, and with it the pair style's energy tally at every sample step, stay)."""
    out = f"{folder}/spam_no_k-{n}-{next(_RUNS)}"   # a new folder each call, as run_cmd's
    return [sys.executable, "-c", NO_K.format(n=n, t_end=t_end, out=out, dt=dt, threads=threads)]


def child_env(threads: int) -> dict:
    """A child's environment: the user's (plain ``lmp`` on libgomp's defaults, not on the settings
    ``configure()`` gave this process) with ``threads`` OpenMP threads."""
    return dict(runtime.user_environ(), OMP_NUM_THREADS=str(max(1, threads)))


SPIN = "10000"   # GOMP_SPINCOUNT of the per-step bench's spinning side (docs/decisions.md, Threads)


def spin_env(threads: int) -> dict:
    """:func:`child_env` with LAMMPS's idle OpenMP threads spinning ``SPIN`` turns before they sleep,
    and no wait policy (libgomp honours the count over it)."""
    env = dict(child_env(threads), GOMP_SPINCOUNT=SPIN)
    env.pop("OMP_WAIT_POLICY", None)
    return env


def spam_vs_lmp(sizes=(64, 128, 256), dt: float = 0.2, threads: int = 2, repeat: int = 3, out=print) -> list[dict]:
    rows = []
    for n in sizes:
        t_end = 190.0 * n / 128
        steps = round(t_end / dt)
        N = n * n
        with tempfile.TemporaryDirectory(prefix="expansion-speed-") as d:
            walls = {"lmp": [], "expansion": []}
            timed(lmp_cmd(n, 0.0, dt, threads, d), d, child_env(threads))    # writes Lucy's table, untimed
            for _ in range(repeat):   # alternate, so a change of the machine's load hits both
                walls["lmp"].append(timed(lmp_cmd(n, t_end, dt, threads, d), d, child_env(threads)))
                walls["expansion"].append(timed(run_cmd("spam", n, t_end, d, "--dt", repr(dt), "--threads",
                                                         str(threads)), d, child_env(threads)))
        lmp, ours = min(walls["lmp"]), min(walls["expansion"])
        row = dict(n=n, N=N, steps=steps, t_end=t_end, lmp_s=lmp, expansion_s=ours,
                   lmp_atom_steps_per_s=N * steps / lmp, expansion_atom_steps_per_s=N * steps / ours,
                   ratio=lmp / ours, walls=walls, **pairwise(walls["expansion"], walls["lmp"]))
        rows.append(row)
        out(f"speed: SPAM n = {n}: lmp {lmp:.2f} s, expansion run spam {ours:.2f} s: {row['ratio']:.2f} of lmp's rate "
            f"(pairs: {pair_text(row)})")
    return rows


def spam_m_vs_spam(sizes=(64, 128, 256), dt: float = 0.2, repeat: int = 3, out=print) -> list[dict]:
    """Wall time per step, whole process, warm: SPAM_M against SPAM at the same dt (so the same
    steps), to t = L/2, three alternating pairs, the best of each."""
    rows = []
    for n in sizes:
        L = Problem(n).box("particles")
        t_end = 0.5 * L
        steps = round(t_end / dt)
        with tempfile.TemporaryDirectory(prefix="expansion-speed-") as d:
            timed(run_cmd("spam_m", 16, 5.0, d), d)      # warm: the numba cache filled before timing
            walls = {"spam": [], "spam_m": []}
            for _ in range(repeat):
                for m in ("spam", "spam_m"):
                    walls[m].append(timed(run_cmd(m, n, t_end, d, "--dt", repr(dt)), d))
        a, b = min(walls["spam"]), min(walls["spam_m"])
        rows.append(dict(n=n, dt=dt, steps=steps, t_end=t_end, spam_s=a, spam_m_s=b,
                         spam_ms_per_step=1e3 * a / steps, spam_m_ms_per_step=1e3 * b / steps, ratio=b / a,
                         walls=walls, **pairwise(walls["spam"], walls["spam_m"])))
        out(f"speed: n = {n}, dt = {dt}, {steps} steps: SPAM {a:.2f} s, SPAM_M {b:.2f} s, whole process: "
            f"SPAM_M / SPAM per step = {b / a:.2f} (pairs: {pair_text(rows[-1])})")
    return rows


def cold_start(n: int = 64, t_end_tau: float = 0.5, out=print) -> list[dict]:
    """What numba's compilation costs a first run: each particle method with an empty numba cache
    (NUMBA_CACHE_DIR a fresh folder: the state of a fresh clone before ``expansion warmup``), then
    again with that cache filled (the state after ``make setup``)."""
    rows = []
    L = Problem(n).box("particles")
    for method in ("spam", "spam_m"):
        with tempfile.TemporaryDirectory(prefix="expansion-cold-") as d:
            env = dict(os.environ, NUMBA_CACHE_DIR=f"{d}/numba-cache")
            walls = []
            for _ in range(2):
                walls.append(timed(run_cmd(method, n, t_end_tau * L, d), d, env))
        rows.append(dict(method=method, n=n, t_end=t_end_tau * L, cold_s=walls[0], warm_s=walls[1],
                         compile_s=walls[0] - walls[1]))
        out(f"speed: {method} n = {n} to t = {t_end_tau * L:.4g}: cold (empty numba cache) {walls[0]:.2f} s, "
            f"warm {walls[1]:.2f} s: the first run costs {walls[0] - walls[1]:.2f} s more")
    return rows


def skin_scan(n: int = 128, skins=(0.5, 1.0, 2.0, 3.0), dt: float = 0.2, repeat: int = 2, out=print) -> list[dict]:
    """The neighbour skin: SPAM through plain ``lmp`` (-var skin) and SPAM_M through ``expansion run
    --skin``, to t = L/2, the best of ``repeat`` for each skin."""
    rows = []
    L = Problem(n).box("particles")
    t_end = 0.5 * L
    with tempfile.TemporaryDirectory(prefix="expansion-skin-") as d:
        timed(run_cmd("spam_m", 16, 5.0, d), d)
        for skin in skins:
            lmp = min(timed(lmp_cmd(n, t_end, dt, 2, d, "skin", repr(skin)), d, child_env(2))
                      for _ in range(repeat))
            walls = []
            for _ in range(repeat):
                walls.append(timed(run_cmd("spam_m", n, t_end, d, "--dt", repr(dt), "--skin", repr(skin)), d))
            rows.append(dict(n=n, dt=dt, skin=skin, spam_lmp_s=lmp, spam_m_s=min(walls)))
            out(f"speed: skin {skin}: SPAM (lmp) {lmp:.2f} s, SPAM_M {min(walls):.2f} s (n = {n}, dt = {dt}, t = {t_end:.4g})")
    return rows


def _env_for(threads: int, policy: str | None, layer: str | None) -> dict:
    env = child_env(threads)
    for key, value in (("OMP_WAIT_POLICY", policy), ("NUMBA_THREADING_LAYER", layer)):
        if value is None:
            env.pop(key, None)        # the package's default (core/runtime.py's configure()), not this process's
        else:
            env[key] = value
    return env


BUSY_CONFIGS = [  # (method, threads, OMP_WAIT_POLICY, numba threading layer); None: the package's default
    ("spam", 1, None, None), ("spam", 2, None, None), ("spam", 2, "active", None),
    ("spam_m", 1, None, None), ("spam_m", 2, None, None), ("spam_m", 2, None, "omp"),
    ("spam_m", 2, "active", "omp"),
]


def busy(n: int = 64, repeat: int = 3, out=print) -> list[dict]:
    """SPAM and SPAM_M at size n, alone and beside a busy loop, for each thread count, OpenMP wait
    policy (LAMMPS's OpenMP threads) and numba threading layer (SPAM_M's fix): the median of ``repeat``."""
    rows = []
    L = Problem(n).box("particles")
    t_end = 0.5 * L
    with tempfile.TemporaryDirectory(prefix="expansion-busy-") as d:
        for method, threads, policy, layer in BUSY_CONFIGS:
            timed(run_cmd(method, 16, 5.0, d, "--threads", str(threads)), d, _env_for(threads, policy, layer))  # warm
            for load in (False, True):
                walls = []
                for _ in range(repeat):
                    hog = subprocess.Popen([sys.executable, "-c", BUSY.format(seconds=600)]) if load else None
                    try:
                        walls.append(timed(run_cmd(method, n, t_end, d, "--threads", str(threads)), d,
                                            _env_for(threads, policy, layer)))
                    finally:
                        if hog is not None:
                            hog.kill()
                            hog.wait()
                row = dict(method=method, n=n, threads=threads, wait_policy=policy or "(default)",
                           threading_layer=layer or "(default)", competing_process=load, median_s=statistics.median(walls),
                           walls=walls)
                rows.append(row)
                out(f"busy: {method} threads {threads}, OMP_WAIT_POLICY {row['wait_policy']}, layer "
                    f"{row['threading_layer']}, {'beside a busy loop' if load else 'alone'}: median {row['median_s']:.2f} s "
                    f"({', '.join(f'{w:.2f}' for w in walls)})")
    return rows


def mdanalysis_rates(sizes=(64, 256), frames: int = 6, workers=(1, 2), out=print) -> list[dict]:
    """Frames per second of the MDAnalysis K(t) path at N = 64^2 and 256^2, serial and with its
    multiprocessing backend."""
    from expansion.analysis.dumps import ke_history   # deferred: MDAnalysis takes a second to import
    rows = []
    for n in sizes:
        L = Problem(n).box("particles")
        with tempfile.TemporaryDirectory(prefix="expansion-dump-") as d:
            every = 0.02 * L
            api.run("spam", n, scene=Scene.table1().with_(t_end=every * (frames - 1), dump_every=every, dump_format="lammps",
                                                          quantities=("K",)), out=Path(d) / "r", dt=0.2)
            for w in workers:
                t0 = time.perf_counter()
                res = ke_history(Path(d) / "r" / "traj.lammpsdump.gz", 0.2, Problem(n).h, L=L,
                                 backend="serial" if w == 1 else "multiprocessing", n_workers=None if w == 1 else w)
                wall = time.perf_counter() - t0
                rows.append(dict(n=n, N=n * n, workers=w, frames=len(res.t), wall_s=wall, frames_per_s=len(res.t) / wall))
                out(f"mdanalysis: N = {n * n}, {w} worker(s): {len(res.t)} frames in {wall:.1f} s, "
                    f"{len(res.t) / wall:.2f} frames/s")
    return rows


def per_step(sizes=(128, 256), lengths=(95.0, 190.0), dt: float = 0.2, threads: int = 2, repeat: int = 3,
             out=print) -> list[dict]:
    """Per step, start-up excluded: plain ``lmp``, ``expansion run spam`` and ``expansion run spam_m``,
    each timed at two run lengths (whole processes); a step is the difference over the steps
    between them. ``repeat`` alternating rounds (each round runs every side at both lengths), a ratio
    per round: their median and range. The start-up of ``expansion run spam`` is broken down from the
    longer run's summary (``wall_s`` against ``loop_s`` and ``sample_s``) and a bare import and a
    first K sample timed in fresh processes.

    Three more sides say where SPAM's gap to ``lmp`` comes from: SPAM for a scene of the energy
    alone (no K samples); plain ``lmp`` with its thermo output at SPAM's sample steps (the pair
    style tallies the energy on those steps, which SPAM needs at every sample: the rate a run
    that records the energy there can reach at best); and SPAM with LAMMPS's idle OpenMP threads
    spinning (``GOMP_SPINCOUNT``) instead of sleeping (the package's default, chosen for a busy
    machine)."""
    short, long_ = lengths
    steps = round((long_ - short) / dt)
    rows = []
    for n in sizes:
        N = n * n
        every = sample_steps(Scene.table1(), Problem(n).box("particles"), dt)
        with tempfile.TemporaryDirectory(prefix="expansion-step-") as d:
            timed(lmp_cmd(n, 0.0, dt, threads, d), d, child_env(threads))     # Lucy's table, untimed
            timed(run_cmd("spam_m", 16, 5.0, d), d)                       # the numba cache, warm
            sides = {  # name -> (command at t_end, environment)
                "lmp": (lambda t: lmp_cmd(n, t, dt, threads, d), child_env(threads)),
                "lmp_tally": (lambda t: lmp_cmd(n, t, dt, threads, d, "thermo_every", every), child_env(threads)),
                **{m: ((lambda t, m=m: run_cmd(m, n, t, d, "--dt", repr(dt), "--threads", str(threads))),
                       child_env(threads)) for m in ("spam", "spam_m")},
                "spam_no_k": (lambda t: no_k_cmd(n, t, dt, threads, d), child_env(threads)),
                "spam_spin": (lambda t: run_cmd("spam", n, t, d, "--dt", repr(dt), "--threads", str(threads)),
                              spin_env(threads)),
            }
            walls = {k: {short: [], long_: []} for k in sides}
            for _ in range(repeat):
                for t_end in (short, long_):
                    for name, (cmd, env) in sides.items():
                        argv = cmd(t_end)
                        walls[name][t_end].append(timed(argv, d, env))
                        if name == "spam":
                            spam_out = argv[argv.index("--out") + 1]   # the last is a long run's
            spam_sum = _summary(spam_out)
        step_s = {k: [(b - a) / steps for a, b in zip(v[short], v[long_])] for k, v in walls.items()}
        ratios = [  # (key, its range's key, the side whose step is the base, the other side)
            ("spam_rate_over_lmp", "spam_rate_range", "spam", "lmp"),
            ("spam_m_over_spam", "spam_m_range", "spam", "spam_m"),
            ("spam_no_k_rate_over_lmp", "spam_no_k_rate_range", "spam_no_k", "lmp"),
            ("lmp_tally_rate_over_lmp", "lmp_tally_rate_range", "lmp_tally", "lmp"),
            ("spam_spin_rate_over_lmp", "spam_spin_rate_range", "spam_spin", "lmp")]
        whole = statistics.median(walls["spam"][long_])
        row = dict(n=n, N=N, dt=dt, threads=threads, lengths=list(lengths), steps=steps, walls=walls,
                   rounds=repeat, sample_every_steps=every, spin_count=int(SPIN),
                   step_ms={k: 1e3 * statistics.median(v) for k, v in step_s.items()},
                   whole_process_lmp_over_spam=statistics.median(walls["lmp"][long_]) / whole,
                   startup=dict(process_s=whole, run_s=spam_sum.get("wall_s"), loop_s=spam_sum.get("loop_s"),
                                sample_s=spam_sum.get("sample_s"), **startup_parts()))
        for key, range_key, base, other in ratios:
            r = pairwise(step_s[base], step_s[other])     # other's step / base's: a rate ratio base / other
            row[key], row[range_key] = r["pair_ratio_median"], _range(r)
        rows.append(row)
        s = row["startup"]
        out(f"speed: per step at n = {n} (t {short:g} -> {long_:g}, {steps} steps): SPAM {row['spam_rate_over_lmp']:.2f} "
            f"of lmp's rate ({row['spam_rate_range'][0]:.2f}-{row['spam_rate_range'][1]:.2f}; without K samples "
            f"{row['spam_no_k_rate_over_lmp']:.2f}; threads spinning {row['spam_spin_rate_over_lmp']:.2f}; lmp itself "
            f"with the energy tallied every {every} steps {row['lmp_tally_rate_over_lmp']:.2f}), SPAM_M / SPAM "
            f"{row['spam_m_over_spam']:.2f} ({row['spam_m_range'][0]:.2f}-{row['spam_m_range'][1]:.2f}); whole process "
            f"lmp / spam {row['whole_process_lmp_over_spam']:.2f}; start-up: imports {s['imports_s']:.2f} s, numba "
            f"{s['numba_s']:.2f} s, set-up {s['run_s'] - s['loop_s']:.2f} s, K samples {s['sample_s']:.2f} s in the loop")
    return rows


def _summary(folder: str) -> dict:
    try:
        return json.loads(Path(folder, "summary.json").read_text())
    except (OSError, ValueError):
        return {}


def startup_parts(repeat: int = 3) -> dict:
    """Fresh processes: the CLI's imports alone, and a first K sample after them (numba loading its
    compiled kernels from the cache); the best of ``repeat``."""
    imports = min(timed([sys.executable, "-c", "import expansion.cli"], ".") for _ in range(repeat))
    first_k = min(timed([sys.executable, "-c", "import numpy as np, expansion.cli, expansion; expansion.configure(); "
                          "from expansion.core.diagnostics import hydrodynamic_ke_particles as k; "
                          "k(np.zeros((4, 2)), np.zeros((4, 2)), 24.0, 6.0)"], ".") for _ in range(repeat))
    return dict(imports_s=imports, numba_s=first_k - imports)
