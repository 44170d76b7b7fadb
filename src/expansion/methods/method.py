"""Method: a name, its settings and how to run it; the registry (:mod:`expansion.methods.registry`)
maps names to Methods, and a plugin makes one with :mod:`expansion.methods.plugin`.

A Method has a ``Params`` frozen dataclass (its settings, every field a CLI flag) and
``run(problem, scene, params, workdir, progress, checkpoint) -> Record``; ``layout`` says which
discretisation of the Problem it uses. It also declares what it can do (``images``, ``dumps``),
what a study needs to know of it (``cost``: the relative price of a zone-step or particle-step,
for ordering a study's rows, costliest first), checks a run before any work
(``validate``), estimates its memory (``memory_bytes``) and names its libraries' versions
(``libraries``). :meth:`Method.tag` is the one name of a run's results folder.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

from expansion.core import params as options
from expansion.core.text import setting


@dataclass(frozen=True)
class Method:
    name: str
    label: str                 # as the paper writes it: SPAM, SPAM_M, Euler, Lagrange
    layout: str                # "particles" or "grid"
    Params: type
    run: Callable
    summary: str
    identity: tuple = ()       # settings that name the run even at their defaults (Euler's eta)
    images: tuple = ()         # the PNGs it can draw: "mesh", "snapshots"
    dumps: bool = False        # writes trajectories (LAMMPS dumps, H5MD)
    validate: Callable | None = None       # (problem, scene, params) -> None or InputError
    memory_bytes: Callable | None = None   # (problem, params) -> peak bytes
    libraries: Callable = dict             # () -> {library: version}
    origin: str = "built-in"               # or the plugin's "distribution version"
    source_hash: str | None = None         # a plugin's: sha256 of its own module files (reuse key)
    cost: float = 1.0                      # relative price of a zone-step or particle-step (row order)
    series: tuple = ({},)      # the settings the studies show side by side (Euler's two eta), the first the main one
    converges: bool = True     # to the inviscid continuum as n grows (conventional SPAM does not: docs/physics.md 7)
    paper: bool = False        # one of the paper's four methods (the stress tests probe these)
    stress_step: tuple | None = None   # (setting, lo, hi): the largest stable step is bisected over it
    inviscid: tuple | None = None      # (n, settings) that switch its dissipation off, for the stress tests
    jitters: bool = True       # its initial lattice or mesh can be jittered (a fixed grid cannot)

    def tag(self, params) -> str:
        """The run's folder name (without ``-n<N>``): the method, its identity settings, then every
        other setting that differs from its default (run-only ones such as threads excluded).
        ``euler-0.05``, ``spam-dt_0.2``, ``lagrange-viscosity_zone``."""
        parts = [self.name] + [setting(getattr(params, k)) for k in self.identity]
        parts += [f"{k}_{setting(v)}" for k, v in options.non_default(params).items() if k not in self.identity]
        return "-".join(parts)

    def display(self, params) -> str:
        """The paper's name of this run's method: ``Euler(0.05)``, ``SPAM_M``."""
        ident = ", ".join(f"{getattr(params, k):.2f}" for k in self.identity)
        return f"{self.label}({ident})" if ident else self.label

    def reference_key(self, params) -> str:
        """The key of the paper's Table I rows for this run (``euler-0.05``)."""
        return "-".join([self.name] + [f"{getattr(params, k):.2f}" for k in self.identity])

    @property
    def built_in(self) -> bool:
        return self.origin == "built-in"
