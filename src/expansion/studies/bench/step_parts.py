"""Where SPAM's step goes, measured inside one process (``expansion bench --part step-parts``, also in
``per-step``).

The per-step figure of :func:`expansion.studies.bench.speed.per_step` is the difference of two
whole processes, and on a shared machine whose speed drifts by tens of percent within minutes
that difference swings by as much again. Here one process holds one LAMMPS session per side, all
on the same lattice, and runs them in turn, a few samples' worth of steps each, round after round:
every round sees the sides under the same machine, and gives one ratio per side. Each side adds
one thing to the one before it:

* ``lammps``: the deck as plain ``lmp`` runs it (thermo every 100 steps, no hook);
* ``hook``: the session's in-run hook at every sample step, doing nothing (thermo kept at 100);
* ``energy``: the energy tallied on the sample steps (thermo there, as a sampled run sets it) and
  read by the hook;
* ``samples``: SPAM's samples without K (:class:`expansion.methods.lammps.sampling.Observers`:
  the velocities, ``K_particles``, the energy, the checks, the held copies for K);
* ``scene``: K evaluated at every ``k_every``-th sample, the Table I scene's samples (K's turns,
  where the run evaluates the held samples too, are left out: they depend on where the run is).

The OpenMP wait policy is read once, when LAMMPS's libgomp loads, so each policy is a process of
its own: the package's default (idle threads sleep) and a short spin (``GOMP_SPINCOUNT``, the
per-step bench's spinning side). Printed and stored, never asserted.
"""
from __future__ import annotations

import json
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from expansion.core.problem import Problem
from expansion.core.scene import Scene
from expansion.methods import spam
from expansion.methods.lammps.sampling import Observers, numba_threads, sample_steps
from expansion.studies.bench.speed import SPIN, child_env, spin_env

SIDES = ("lammps", "hook", "energy", "samples", "scene")
CHILD = "from expansion.studies.bench.step_parts import child_main\nchild_main({args!r})\n"


def measure_here(n: int, rounds: int, threads: int = 2, steps: int | None = None) -> dict:
    """The sides of the module docstring at n, in this process: per side its seconds per run
    (``rounds`` runs of ``steps`` after an untimed one; default whole K cadences, about a second
    at n >= 128), and what its hook did (calls, samples, K evaluations)."""
    problem, scene = Problem(n), Scene.table1()
    L, params = problem.box("particles"), spam.Params(threads=threads)
    every = sample_steps(scene, L, params.dt)
    steps = steps or every * scene.k_every * max(1, round(5 * (128 / n) ** 2))
    counts = {s: dict(calls=0, samples=0, k=0) for s in SIDES}
    sessions, walls = {}, {s: [] for s in SIDES}
    with tempfile.TemporaryDirectory(prefix="expansion-step-parts-") as d, numba_threads(threads):
        try:
            for side in SIDES:
                folder = Path(d, side)
                folder.mkdir()
                s, _ = spam.open_session(problem, scene, params, folder, hooked=side != "lammps")
                sessions[side] = s
                if side == "hook":
                    s.command("thermo 100")          # the hook alone: no thermo output, which asks for the energy, on its steps
                if side != "lammps":
                    s.on_step = _sampler(side, s, Observers(s, problem, scene, L), scene.k_every, counts[side])
            for r in range(rounds + 1):
                for side, s in sessions.items():
                    t0 = time.perf_counter()
                    s.run(steps)
                    if r:
                        walls[side].append(time.perf_counter() - t0)
            ended = {side: s.step for side, s in sessions.items()}
        finally:
            for s in sessions.values():
                s.close()
    return dict(n=n, steps_per_run=steps, sample_every_steps=every, k_every=scene.k_every, rounds=rounds,
                threads=threads, walls=walls, counts=counts, ended_at_step=ended)


def _sampler(side: str, session, obs, k_every: int, count: dict):
    """The hook's work on one side; ``count`` tallies its calls, its samples and its K evaluations."""
    def on_step(step: int) -> bool:
        count["calls"] += 1
        if side == "hook":
            return False
        count["samples"] += 1
        if side == "energy":
            session.internal_energy()
            return False
        coarse = side == "scene" and count["samples"] % k_every == 0
        values, _E, _held = obs.sample(hold=not coarse)
        count["k"] += "K" in values
        return False
    return on_step


def summarise(raw: dict) -> dict:
    """Per side: ms per step (median of the runs) and its rate against ``lammps`` per round,
    median and quartiles."""
    base, steps = raw["walls"]["lammps"], raw["steps_per_run"]
    sides = {}
    for side, walls in raw["walls"].items():
        ratios = sorted(b / w for b, w in zip(base, walls))
        q = statistics.quantiles(ratios, n=4) if len(ratios) > 1 else [ratios[0]] * 3
        sides[side] = dict(ms_per_step=1e3 * statistics.median(walls) / steps, rate_over_lammps=statistics.median(ratios),
                           rate_quartiles=[q[0], q[2]], **raw["counts"][side])
    return dict({k: v for k, v in raw.items() if k not in ("walls", "counts")}, sides=sides)


def child_main(args: dict) -> None:
    """The child process's entry: one :func:`measure_here`, its result as JSON on the last line."""
    print(json.dumps(measure_here(**args)), flush=True)


def measure(sizes=(128, 256), rounds: int = 20, threads: int = 2, steps: int | None = None, out=print) -> list[dict]:
    """:func:`measure_here` in a fresh process per size and policy; one summarised row each."""
    policies = {"sleep (the default)": child_env(threads), f"spin (GOMP_SPINCOUNT={SPIN})": spin_env(threads)}
    rows = []
    for n in sizes:
        for policy, env in policies.items():
            args = dict(n=n, rounds=rounds, threads=threads, steps=steps)
            r = subprocess.run([sys.executable, "-c", CHILD.format(args=args)], env=env, capture_output=True, text=True)
            if r.returncode != 0:
                raise RuntimeError(f"the step-parts child at n = {n} failed ({r.returncode}): {r.stderr.strip()[-300:]}")
            row = dict(summarise(json.loads(r.stdout.strip().splitlines()[-1])), policy=policy)
            rows.append(row)
            out(f"speed: step parts at n = {n}, idle threads {policy}, {rounds} rounds of {row['steps_per_run']} steps: "
                + ", ".join(f"{s} {v['rate_over_lammps']:.3f}" for s, v in row["sides"].items())
                + " of LAMMPS alone's rate")
    return rows
