"""SPAM's step against LAMMPS alone: inside one process, side by side, and as whole processes.

``StepParts``: one process holds one LAMMPS session per side, all on the same lattice, and runs
them in turn, a K cadence of steps each, round after round; every round sees the sides under the
same machine and gives one ratio per side (a machine whose speed drifts by tens of percent within
minutes makes a difference of two whole processes swing by as much again). Each side adds one
thing to the one before:

* ``lammps``: the deck as plain ``lmp`` runs it (thermo every 100 steps, no hook);
* ``hook``: the session's in-run hook at every sample step, doing nothing;
* ``energy``: the energy tallied on the sample steps (thermo there) and read by the hook;
* ``samples``: SPAM's samples without K (velocities, ``K_particles``, the energy, the checks, the
  held copies for K);
* ``scene``: K at every ``k_every``-th sample, the Table I scene's samples.

The OpenMP wait policy is read once, when LAMMPS's libgomp loads, so each policy (the package's
sleeping idle threads, or a short spin) is a child process of its own. Tracked: each side's rate
over LAMMPS alone's, the median of the rounds and its quartiles.

``Process``: plain ``lmp``, ``expansion run spam`` and ``spam_m`` (and three sides that say where
the gap comes from: SPAM for a scene of the energy alone, ``lmp`` with its energy tallied at SPAM's
sample steps, SPAM with its idle threads spinning), each a fresh process at two run lengths; a step
is the difference over the steps between them, in alternating rounds. Tracked: the rates over
``lmp``'s (SPAM_M over SPAM's), the median over the rounds.

``Steps``: the absolute seconds of one K cadence of each side, in asv's own statistics.
"""
from __future__ import annotations

import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from expansion.core.problem import Problem
from expansion.core.scene import Scene
from expansion.methods import spam
from expansion.methods.lammps.sampling import Observers, numba_threads, sample_steps

from . import support

SIDES = ("lammps", "hook", "energy", "samples", "scene")
POLICIES = {"sleep": support.child_env, "spin": support.spin_env}
SIZES = (128, 256)
ROUNDS = 20
HERE = Path(__file__).resolve().parents[1]   # benchmarks/, so that a child process imports this module


class _Sides:
    """One SPAM session per side at n (module docstring), in a temporary folder; :meth:`run` one side."""

    def __init__(self, n: int, threads: int = 2, sides=SIDES, cadences: int | None = None):
        problem, scene = Problem(n), Scene.table1()
        L, params = problem.box("particles"), spam.Params(threads=threads)
        self.every = sample_steps(scene, L, params.dt)
        self.k_every = scene.k_every
        cadences = cadences or max(1, round(5 * (128 / n) ** 2))   # 5 cadences at 128^2 (120 steps), 1 at 256^2 (48)
        self.steps = self.every * scene.k_every * cadences
        self.counts = {s: dict(calls=0, samples=0, k=0) for s in sides}
        self.tmp = tempfile.TemporaryDirectory(prefix="expansion-bench-steps-")
        self.threads = numba_threads(threads)
        self.threads.__enter__()
        self.sessions = {}
        for side in sides:
            folder = Path(self.tmp.name, side)
            folder.mkdir()
            s, _ = spam.open_session(problem, scene, params, folder, hooked=side != "lammps")
            self.sessions[side] = s
            if side == "hook":
                s.command("thermo 100")       # the hook alone: no thermo output (the energy) on its steps
            if side != "lammps":
                s.on_step = _sampler(side, s, Observers(s, problem, scene, L), scene.k_every, self.counts[side])

    def run(self, side: str) -> float:
        t0 = time.perf_counter()
        self.sessions[side].run(self.steps)
        return time.perf_counter() - t0

    def close(self):
        for s in self.sessions.values():
            s.close()
        self.threads.__exit__(None, None, None)
        self.tmp.cleanup()


def _sampler(side: str, session, obs, k_every: int, count: dict):
    """The hook's work on one side; ``count`` tallies its calls, samples and K evaluations."""
    def on_step(step: int) -> bool:
        count["calls"] += 1
        if side == "hook":
            return False
        count["samples"] += 1
        if side == "energy":
            session.internal_energy()
            return False
        coarse = side == "scene" and count["samples"] % k_every == 0
        values, _E, _held = obs.observe(hold=not coarse)
        count["k"] += "K" in values
        return False
    return on_step


def paired_rounds(n: int, rounds: int = ROUNDS, threads: int = 2, cadences: int | None = None) -> dict:
    """The sides' rates over ``lammps`` per round (each side after an untimed run): {side: [ratios]},
    what each side's hook did, the steps a run, the steps between samples and K's cadence in samples."""
    sides = _Sides(n, threads, cadences=cadences)
    try:
        walls = {s: [] for s in SIDES}
        for r in range(rounds + 1):
            for side in SIDES:
                w = sides.run(side)
                if r:
                    walls[side].append(w)
        ratios = {side: [b / w for b, w in zip(walls["lammps"], walls[side])] for side in SIDES}
        return dict(ratios=ratios, counts=sides.counts, steps=sides.steps, every=sides.every, k_every=sides.k_every)
    finally:
        sides.close()


CHILD = "import json, sys\nsys.path.insert(0, {here!r})\nfrom benchmarks.per_step import paired_rounds\n" \
        "print(json.dumps(paired_rounds({n}, {rounds})))\n"


class StepParts:
    """Each side's rate over LAMMPS alone's, in one process per wait policy (module docstring)."""

    params = (list(SIZES), list(POLICIES), list(SIDES))
    param_names = ["n", "policy", "side"]
    timeout = 1800

    def setup_cache(self):
        out = {}
        for n in SIZES:
            for policy, env in POLICIES.items():
                r = subprocess.run([sys.executable, "-c", CHILD.format(here=str(HERE), n=n, rounds=ROUNDS)],
                                   env=env(2), capture_output=True, text=True)
                if r.returncode != 0:
                    raise RuntimeError(f"the step-parts child at n = {n} failed: {r.stderr.strip()[-300:]}")
                out[f"{n}-{policy}"] = json.loads(r.stdout.strip().splitlines()[-1])
        return out

    def track_rate_over_lammps(self, cache, n, policy, side):
        return support.median_and_quartiles(cache[f"{n}-{policy}"]["ratios"][side])[0]

    def track_rate_q25(self, cache, n, policy, side):
        return support.median_and_quartiles(cache[f"{n}-{policy}"]["ratios"][side])[1]

    def track_rate_q75(self, cache, n, policy, side):
        return support.median_and_quartiles(cache[f"{n}-{policy}"]["ratios"][side])[2]


class Steps:
    """Seconds of one K cadence of steps of each side, the package's wait policy (asv's statistics)."""

    params = (list(SIZES), list(SIDES))
    param_names = ["n", "side"]
    number, repeat, warmup_time = 1, (3, 10, 60.0), 0.0
    timeout = 600

    def setup(self, n, side):
        self.sides = _Sides(n, sides=(side,))
        self.sides.run(side)    # untimed: the set-up of the first run

    def teardown(self, n, side):
        self.sides.close()

    def time_k_cadence(self, n, side):
        self.sides.run(side)


LENGTHS = (95.0, 190.0)   # a step is the difference of runs to these times over the steps between them
NO_K = ("import expansion\nfrom expansion.core.scene import Scene\n"
        "expansion.run('spam', {n}, scene=Scene.table1().with_(t_end={t_end!r}, quantities=('energy',)), out={out!r}, "
        "dt={dt!r}, threads={threads})\n")


def process_rounds(n: int, rounds: int = 3, dt: float = 0.2, threads: int = 2) -> dict:
    """Per step, start-up excluded, of each whole-process side (module docstring): {side: [seconds
    per step per round]}."""
    short, long_ = LENGTHS
    steps = round((long_ - short) / dt)
    every = sample_steps(Scene.table1(), Problem(n).box("particles"), dt)
    count = iter(range(10 ** 6))
    with tempfile.TemporaryDirectory(prefix="expansion-bench-process-") as d:
        out = lambda name: f"{d}/{name}-{next(count)}"   # noqa: E731 (every run its own new folder)
        support.timed(support.lmp_cmd(n, 0.0, dt, threads, d), d, support.child_env(threads))   # Lucy's table
        support.timed(support.run_cmd("spam_m", 16, 5.0, out("warm")), d)                      # the numba cache
        flags = ("--dt", repr(dt), "--threads", str(threads))
        sides = {
            "lmp": (lambda t: support.lmp_cmd(n, t, dt, threads, d), support.child_env(threads)),
            "lmp_tally": (lambda t: support.lmp_cmd(n, t, dt, threads, d, "thermo_every", every), support.child_env(threads)),
            "spam": (lambda t: support.run_cmd("spam", n, t, out("spam"), *flags), support.child_env(threads)),
            "spam_m": (lambda t: support.run_cmd("spam_m", n, t, out("spam_m"), *flags), support.child_env(threads)),
            "spam_no_k": (lambda t: [sys.executable, "-c", NO_K.format(n=n, t_end=t, out=out("no_k"), dt=dt, threads=threads)],
                          support.child_env(threads)),
            "spam_spin": (lambda t: support.run_cmd("spam", n, t, out("spin"), *flags), support.spin_env(threads)),
        }
        walls = {k: {short: [], long_: []} for k in sides}
        for _ in range(rounds):
            for t_end in (short, long_):
                for name, (cmd, env) in sides.items():
                    walls[name][t_end].append(support.timed(cmd(t_end), d, env))
    return {k: [(b - a) / steps for a, b in zip(v[short], v[long_])] for k, v in walls.items()}


PROCESS_RATIOS = {  # tracked name -> (the side whose step is the base, the other)
    "spam_over_lmp": ("spam", "lmp"), "spam_m_over_spam": ("spam_m", "spam"), "spam_no_k_over_lmp": ("spam_no_k", "lmp"),
    "lmp_tally_over_lmp": ("lmp_tally", "lmp"), "spam_spin_over_lmp": ("spam_spin", "lmp")}


class Process:
    """Whole processes: the rates of ``PROCESS_RATIOS`` (the other's step over the side's: SPAM at
    0.8 runs at 0.8 of plain lmp's rate), the median over alternating rounds."""

    params = (list(SIZES), list(PROCESS_RATIOS))
    param_names = ["n", "ratio"]
    timeout = 3600

    def setup_cache(self):
        return {str(n): process_rounds(n) for n in SIZES}

    def track_rate(self, cache, n, ratio):
        side, base = PROCESS_RATIOS[ratio]
        steps = cache[str(n)]
        return support.median_and_quartiles([b / s for s, b in zip(steps[side], steps[base])])[0]
