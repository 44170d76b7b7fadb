"""Scene: a Problem plus what to record, when, and when to stop.

A scene declares its work; a method computes and writes nothing else: each quantity the scene
lists has one observer in each method that offers it, called only at sample times, and a quantity
the scene does not list is never computed. Times given in units of the sound traversal time
tau = L / c_max = L (docs/physics.md 1) are marked ``_tau``; the method turns them into time units with its
own L.

Quantities (history columns in brackets)
----------------------------------------
``K`` (K)
    the hydrodynamic kinetic energy of docs/physics.md 4, every method;
``K_particles`` (K_particles)
    sum_i m v_i^2 / 2, fluctuations included: particle methods only;
``energy`` (U, E)
    internal and total energy; ``momentum`` (px, py); ``mass`` (mass): grid methods;
``entropy`` (S)
    the coarse-grained entropy per particle or unit mass (docs/physics.md 6);
``health`` (K_cb; E_hg, inverted)
    a method's own checks: Euler's checkerboard energy, Lagrange's hourglass energy and inverted zones;
``dissipation`` (W_q, W_hg)
    Lagrange: the work done by the artificial viscosity and the hourglass control so far.

A method skips a listed quantity it does not offer (the Record says which); the stability guard
(energy drift beyond ``max_drift``, non-finite values, the method's own positivity checks) runs
whatever the scene lists. The columns of ``K``, ``K_particles``, ``energy``, ``momentum``, ``mass``
and ``entropy`` are fixed (``FIXED_COLUMNS``: an observer that returns others is refused);
``health`` and ``dissipation`` are a method's own, and the columns listed are those that say a
method recorded them.

Stop rules
----------
``first-min``
    Stop once the first minimum of K(t) after its first maximum is confirmed
    (see :func:`expansion.core.diagnostics.first_extrema`), or at the cap ``t_end_tau`` if it
    never is (the summary then says so).
``t-end``
    Run to ``t_end`` (time units) or ``t_end_tau``.
"""
from __future__ import annotations

import math
import re
from dataclasses import dataclass, replace

from expansion.core.errors import InputError

QUANTITIES = ("K", "K_particles", "energy", "momentum", "mass", "entropy", "health", "dissipation")
# the columns each quantity writes into history.csv (health and dissipation: a method's own checks;
# these are the columns that say a method recorded them, each method adds its others)
COLUMNS = dict(K=("K",), K_particles=("K_particles",), energy=("U", "E"), momentum=("px", "py"), mass=("mass",),
               entropy=("S",), health=("K_cb", "E_hg"), dissipation=("W_q",))
FIXED_COLUMNS = ("K", "K_particles", "energy", "momentum", "mass", "entropy")
STOPS = ("first-min", "t-end")
MAX_DRIFT = 0.02   # the energy guard's default: a conservative method drifts by 1e-5 (SPAM) to 1e-14 (grids)
IMAGES = ("mesh", "snapshots")
EXPECTED_STOP_TAU = 0.9   # the first minimum is confirmed near t = 0.83-0.86 L in every Table I run


DUMP_FORMATS = ("h5md", "lammps")


@dataclass(frozen=True)
class Scene:
    """What to record, when, and when to stop.

    Parameters
    ----------
    name : scene name (``table1``, ``figures``, ``free-expansion``, ``bench``, ...): the results
        folder ``results/<name>/``.
    problem : the Problem name this scene is for.
    sample_every_tau : spacing of the samples, in tau; None: a sample after every step (grid methods).
    stop : ``first-min`` or ``t-end``.
    t_end_tau : end time (``t-end``) or cap (``first-min``), in tau.
    t_end : end time in time units; overrides ``t_end_tau`` and implies ``t-end``.
    snapshots_tau : times (in tau) at which particle / mesh snapshots are kept.
    fields_tau : times (in tau) at which the method's fields (rho, u, v, P at its own points) are
        kept, for a scene scored against an exact answer (the double shock tube: its end).
    dump_every : trajectory frame spacing in time units (particle methods; None: no trajectory).
    dump_format : ``h5md`` (the default: the driver writes ``traj.h5md`` through MDAnalysis's H5MD
        writer; docs/decisions.md) or ``lammps`` (LAMMPS writes its gzip text dump
        ``traj.lammpsdump.gz``, as plain ``lmp`` does).
    quantities : the recorded time series, a subset of QUANTITIES.
    rise : relative rise (drop) of K that confirms a minimum (maximum).
    images : PNGs to write beside the record: ``mesh`` (the initial and final Lagrangian mesh),
        ``snapshots`` (the snapshots in one panel row).
    checkpoint_every : time units between checkpoints, None: none.
    max_drift : the energy guard: the run stops as unstable once the total energy's drift
        max_t |E(t) - E(0)| / |E(0)| (the absolute change where E(0) = 0) exceeds it, for every method
        (default 0.02; None: recorded, never a stop).
    k_every : a method whose K is dear (the particle methods' grid deposit) evaluates it at every
        ``k_every``-th sample and at every sample in the two spans around each turn of those, and
        keeps only those samples (:mod:`expansion.core.thinning`: the first extrema are those of the
        full cadence); the grid methods' K is cheap and they keep every sample. 1: every sample.
    """

    name: str
    problem: str = "sinusoid"
    sample_every_tau: float | None = 1.0 / 200.0
    stop: str = "first-min"
    t_end_tau: float = 3.0
    t_end: float | None = None
    snapshots_tau: tuple[float, ...] = ()
    fields_tau: tuple[float, ...] = ()
    dump_every: float | None = None
    dump_format: str = "h5md"
    quantities: tuple[str, ...] = ("K", "K_particles", "energy", "health", "dissipation")
    rise: float = 0.05
    images: tuple[str, ...] = ()
    checkpoint_every: float | None = None
    k_every: int = 1
    max_drift: float | None = MAX_DRIFT

    def __post_init__(self):
        if self.stop not in STOPS:
            raise InputError(f"unknown stop rule {self.stop!r}; choose from {', '.join(STOPS)}")
        bad = set(self.quantities) - set(QUANTITIES)
        if bad:
            raise InputError(f"unknown quantities {sorted(bad)}; choose from {', '.join(QUANTITIES)}")
        if self.stop == "first-min" and "K" not in self.quantities:
            raise InputError("the first-min stop rule needs the quantity K")
        for key in ("sample_every_tau", "t_end_tau", "t_end", "dump_every", "checkpoint_every", "rise", "max_drift"):
            v = getattr(self, key)
            if v is not None and not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise InputError(f"{key.replace('_', '-')} must be a positive finite number, got {v!r}")
        if self.dump_format not in DUMP_FORMATS:
            raise InputError(f"unknown dump format {self.dump_format!r}; choose from {', '.join(DUMP_FORMATS)}")
        if isinstance(self.k_every, bool) or not isinstance(self.k_every, int) or self.k_every < 1:
            raise InputError(f"k-every must be a whole number of samples >= 1, got {self.k_every!r}")
        if any(not (math.isfinite(x) and x >= 0) for x in self.snapshots_tau + self.fields_tau):
            raise InputError(f"snapshot and field times must be finite and >= 0, got {self.snapshots_tau + self.fields_tau}")
        if set(self.images) - set(IMAGES):
            raise InputError(f"unknown images {sorted(set(self.images) - set(IMAGES))}; choose from {', '.join(IMAGES)}")

    # -- named scenes -------------------------------------------------------
    @classmethod
    def table1(cls) -> "Scene":
        """K(t) until its first minimum is confirmed (Table I), with the energy and the method's checks;
        a particle run evaluates K at every 4th sample (tau/50) and at every sample around its turns."""
        return cls(name="table1", k_every=4)

    @classmethod
    def figures(cls) -> "Scene":
        """Snapshots at t/tau = 1/8, 1/4, 1/2, 1, 2 and K(t) to 2 tau (Figs. 4-7)."""
        return cls(name="figures", stop="t-end", t_end_tau=2.0, snapshots_tau=(0.125, 0.25, 0.5, 1.0, 2.0),
                   quantities=("K", "K_particles", "energy", "health"))

    @classmethod
    def free_expansion(cls) -> "Scene":
        """The fourfold free expansion (Fig. 2): snapshots, K(t), entropy and (grids) mass to 2 tau, and
        the fields at four early times, whose front along the centre line is set against the exact
        1-D rarefaction into vacuum (its front at 2 c0)."""
        return cls(name="free-expansion", problem="free-expansion", stop="t-end", t_end_tau=2.0,
                   sample_every_tau=1.0 / 100.0, snapshots_tau=(0.125, 0.25, 0.5, 1.0, 2.0),
                   quantities=("K", "K_particles", "energy", "entropy", "health", "mass", "dissipation"),
                   images=("snapshots",),
                   fields_tau=(1 / 64, 1 / 32, 3 / 64, 1 / 16))

    @classmethod
    def riemann(cls) -> "Scene":
        """The periodic double shock tube (docs/physics.md 8) to t = 0.2 L, before the waves of its two
        interfaces meet: K(t) every tau/500 (against the exact K, linear in t), the conserved totals,
        and the fields at the end (against the exact solution)."""
        return cls(name="riemann", problem="riemann", stop="t-end", t_end_tau=0.2, sample_every_tau=1.0 / 500.0,
                   quantities=("K", "K_particles", "energy", "momentum", "mass"), fields_tau=(0.2,))

    @classmethod
    def reference(cls) -> "Scene":
        """The continuum ladder's runs (``expansion reference``): K after every step to t = L, and the
        conserved totals; the CFL limit alone sets the steps."""
        return cls(name="reference", stop="t-end", t_end_tau=1.0, sample_every_tau=None,
                   quantities=("K", "energy", "momentum", "mass"))

    @classmethod
    def named(cls, name: str) -> "Scene":
        if name not in SCENES:
            raise InputError(f"unknown scene {name!r}; choose from {', '.join(SCENES)}")
        return SCENES[name]()

    # -- derived ------------------------------------------------------------
    def with_(self, **changes) -> "Scene":
        """A copy with ``changes``. Giving ``t_end`` switches the stop rule to ``t-end`` and renames
        the scene (``table1-t60``), so its results never take the place of the named scene's."""
        if changes.get("t_end") is not None:
            changes.setdefault("stop", "t-end")
            changes.setdefault("name", f"{re.sub(r'-t[0-9.e+-]+$', '', self.name)}-t{changes['t_end']:g}")
        return replace(self, **changes)

    def end_time(self, L: float) -> float:
        """End time (t-end) or cap (first-min), in time units, for box side L."""
        return self.t_end if self.t_end is not None else self.t_end_tau * L

    def sample_interval(self, L: float) -> float | None:
        """Spacing of samples in time units (None: every step)."""
        return None if self.sample_every_tau is None else self.sample_every_tau * L

    def progress_total(self, L: float, t: float) -> float:
        """The time a run at time t expects to stop at, for progress bars: the end time, or for
        ``first-min`` about 0.9 L (then a little beyond t, up to the cap)."""
        cap = self.end_time(L)
        if self.stop != "first-min":
            return cap
        return min(cap, max(EXPECTED_STOP_TAU * L, t + 0.05 * L))


SCENES = {"table1": Scene.table1, "figures": Scene.figures, "free-expansion": Scene.free_expansion,
          "riemann": Scene.riemann, "reference": Scene.reference}
