"""The method registry: name -> Method. No if-chains on method names elsewhere.

A Method has a ``Params`` frozen dataclass (its settings, every field a CLI flag) and
``run(problem, scene, params, workdir, progress, checkpoint) -> Record``; ``layout`` says which
discretisation of the Problem it uses. It also declares what it can do (``images``, ``dumps``),
checks a run before any work (``validate``), estimates its memory (``memory_bytes``) and names its
libraries' versions (``libraries``). :meth:`Method.tag` is the one name of a run's results folder.

Installed packages add methods under the entry-point group ``expansion.methods``: each entry point
names a :class:`Method` (``expansion.plugin.grid_method`` makes one from a solver class). They are
loaded on first use (``import expansion`` loads none), each with its distribution and version as
its ``origin``; one that fails to load, or is not a Method, is set aside with the cause, and the
built-in methods keep working (:func:`plugin_errors`).
"""
from __future__ import annotations

import dataclasses
import functools
from dataclasses import dataclass
from importlib import metadata
from typing import Callable

from expansion.core import params as options
from expansion.core.errors import InputError
from expansion.core.text import setting
from expansion.methods import euler, fv, lagrange, spam, spam_m
from expansion.methods.lammps import runner as lammps_runner


@functools.lru_cache(maxsize=1)
def _lammps_versions() -> dict:
    try:
        return dict(lammps=lammps_runner.lammps_version())
    except lammps_runner.LammpsUnavailable:
        return dict(lammps=None)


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
    dumps: bool = False        # writes LAMMPS dumps
    validate: Callable | None = None       # (problem, scene, params) -> None or InputError
    memory_bytes: Callable | None = None   # (problem, params) -> peak bytes
    libraries: Callable = dict             # () -> {library: version}
    origin: str = "built-in"               # or the plugin's "distribution version"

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


METHODS = {
    "spam": Method("spam", "SPAM", "particles", spam.Params, spam.run,
                   "conventional smooth particles: Lucy-potential pair MD in LAMMPS",
                   images=("snapshots",), dumps=True, validate=spam.validate, memory_bytes=spam.memory_bytes,
                   libraries=_lammps_versions),
    "spam_m": Method("spam_m", "SPAM_M", "particles", spam_m.Params, spam_m.run,
                     "Monaghan's smooth particles: XSPH + artificial viscosity, a Python fix on LAMMPS",
                     images=("snapshots",), dumps=True, validate=spam_m.validate, memory_bytes=spam_m.memory_bytes,
                     libraries=_lammps_versions),
    "euler": Method("euler", "Euler", "grid", euler.Params, euler.run,
                    "staggered fixed grid with viscosity and heat conduction (compiled numba kernels)",
                    identity=("eta",), memory_bytes=euler.memory_bytes),
    "lagrange": Method("lagrange", "Lagrange", "grid", lagrange.Params, lagrange.run,
                       "quadrilateral moving grid, compatible hydro, edge viscosity, hourglass control",
                       images=("mesh",), memory_bytes=lagrange.memory_bytes),
    "fv": Method("fv", "fv", "grid", fv.Params, fv.run,
                 "the inviscid continuum by pyro-hydro's finite volumes (unsplit CTU, PLM, HLLC): the yardstick",
                 memory_bytes=fv.memory_bytes, libraries=fv.libraries),
}


GROUP = "expansion.methods"


def _entry_points(group: str):
    return metadata.entry_points(group=group)


@functools.lru_cache(maxsize=1)
def _plugins() -> tuple[dict, dict]:
    """(methods, errors) of the installed plugins: name -> Method, name -> why it is set aside."""
    found, errors = {}, {}
    for ep in _entry_points(GROUP):
        dist = f"{ep.dist.name} {ep.dist.version}" if getattr(ep, "dist", None) is not None else "an unknown distribution"
        try:
            m = ep.load()
            if not isinstance(m, Method):
                raise TypeError(f"{ep.value} is a {type(m).__name__}, not an expansion Method "
                                "(make one with expansion.plugin.grid_method)")
            if m.name != ep.name:
                raise ValueError(f"its entry point is named {ep.name!r} but its Method {m.name!r}")
            if m.name in METHODS:
                raise ValueError(f"{m.name!r} is a built-in method's name")
            dataclasses.fields(m.Params)          # a frozen dataclass of settings, as every method's
            found[m.name] = dataclasses.replace(m, origin=dist)
        except Exception as exc:  # a broken plugin is the user's: one line, the built-ins unharmed
            text = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
            errors[ep.name] = f"plugin method {ep.name!r} ({dist}) cannot be used: {type(exc).__name__}: {text}"
    return found, errors


def all_methods() -> dict[str, Method]:
    """The built-in methods, then the plugins that loaded."""
    return {**METHODS, **_plugins()[0]}


def plugin_errors() -> dict[str, str]:
    return dict(_plugins()[1])


def get(name: str) -> Method:
    if isinstance(name, str) and name in METHODS:
        return METHODS[name]
    found, errors = _plugins()
    if isinstance(name, str) and name in found:
        return found[name]
    if isinstance(name, str) and name in errors:
        raise InputError(errors[name])
    raise InputError(f"unknown method {name!r}; choose from {', '.join(all_methods())}")
