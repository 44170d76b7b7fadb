"""The method registry: name -> :class:`~expansion.methods.method.Method`. No if-chains on method
names elsewhere.

Installed packages add methods under the entry-point group ``expansion.methods``: each entry point
names a Method (:func:`expansion.methods.plugin.grid_method` makes one from a solver class). They
are loaded on first use (``import expansion`` loads none), each with its distribution and version
as its ``origin`` and a hash of its own module files as its ``source_hash`` (a finished run is
reused only by the same plugin code). One that fails to load, is not a Method, takes a built-in
name, or shares its name with another plugin, is set aside with the cause (both of two that clash),
and the built-in methods keep working (:func:`plugin_errors`). A plugin's run that raises is
reported as that plugin's failure (:class:`expansion.core.errors.PluginError`), never as the
package's.
"""
from __future__ import annotations

import dataclasses
import functools
import hashlib
import importlib.util
import traceback
from importlib import metadata
from pathlib import Path

from expansion.core.errors import ContractError, InputError, PluginError
from expansion.methods import euler, fv, lagrange, spam, spam_m
from expansion.methods.lammps import runner as lammps_runner
from expansion.methods.method import Method


@functools.lru_cache(maxsize=1)
def _lammps_versions() -> dict:
    try:
        return dict(lammps=lammps_runner.lammps_version())
    except lammps_runner.LammpsUnavailable:
        return dict(lammps=None)


METHODS = {
    "spam": Method("spam", "SPAM", "particles", spam.Params, spam.run,
                   "conventional smooth particles: Lucy-potential pair MD in LAMMPS",
                   images=("snapshots",), dumps=True, validate=spam.validate, memory_bytes=spam.memory_bytes,
                   libraries=_lammps_versions, cost=8.0, converges=False, paper=True, stress_step=("dt", 0.05, 8.0)),
    "spam_m": Method("spam_m", "SPAM_M", "particles", spam_m.Params, spam_m.run,
                     "Monaghan's smooth particles: XSPH + artificial viscosity, a Python fix on LAMMPS",
                     images=("snapshots",), dumps=True, validate=spam_m.validate, memory_bytes=spam_m.memory_bytes,
                     libraries=_lammps_versions, cost=16.0, paper=True, stress_step=("dt", 0.05, 8.0),
                     inviscid=(32, dict(alpha=0.0, beta=0.0))),
    "euler": Method("euler", "Euler", "grid", euler.Params, euler.run,
                    "staggered fixed grid with viscosity and heat conduction (compiled numba kernels)",
                    identity=("eta",), memory_bytes=euler.memory_bytes, series=({"eta": 0.05}, {"eta": 0.10}),
                    paper=True, stress_step=("cfl", 0.1, 4.0), inviscid=(24, dict(eta=0.0)), jitters=False),
    "lagrange": Method("lagrange", "Lagrange", "grid", lagrange.Params, lagrange.run,
                       "quadrilateral moving grid, compatible hydro, edge viscosity, hourglass control",
                       images=("mesh",), memory_bytes=lagrange.memory_bytes, paper=True,
                       stress_step=("cfl", 0.05, 4.0), inviscid=(24, dict(controls=False))),
    "fv": Method("fv", "fv", "grid", fv.Params, fv.run,
                 "the inviscid continuum by pyro-hydro's finite volumes (unsplit CTU, PLM, HLLC): the yardstick",
                 memory_bytes=fv.memory_bytes, libraries=fv.libraries, cost=6.0, jitters=False),
}


GROUP = "expansion.methods"


def _entry_points(group: str):
    return metadata.entry_points(group=group)


def module_files(module: str) -> list[Path]:
    """The source files of the top-level package or module that ``module`` lives in (a plugin's own
    code, wherever it is installed: an editable checkout too)."""
    top = module.split(".")[0]
    spec = importlib.util.find_spec(top)
    if spec is None:
        return []
    if spec.submodule_search_locations:
        return sorted(f for d in spec.submodule_search_locations for f in Path(d).rglob("*.py"))
    return [Path(spec.origin)] if spec.origin and spec.origin not in ("built-in", "frozen") else []


def source_hash(files: list[Path]) -> str:
    """sha256 (16 hex digits) of the files' names and bytes."""
    h = hashlib.sha256()
    for f in files:
        h.update(f.name.encode())
        h.update(f.read_bytes())
    return h.hexdigest()[:16]


def _describe(ep) -> str:
    return f"{ep.dist.name} {ep.dist.version}" if getattr(ep, "dist", None) is not None else "an unknown distribution"


def _load(ep) -> tuple[Method, str]:
    """(the Method an entry point names, checked, and the hash of its module's files); TypeError or
    ValueError says what is wrong."""
    m = ep.load()
    if not isinstance(m, Method):
        raise TypeError(f"{ep.value} is a {type(m).__name__}, not an expansion Method "
                        "(make one with expansion.methods.plugin.grid_method or particle_method)")
    if m.name != ep.name:
        raise ValueError(f"its entry point is named {ep.name!r} but its Method {m.name!r}")
    if m.name in METHODS:
        raise ValueError(f"{m.name!r} is a built-in method's name")
    dataclasses.fields(m.Params)          # a frozen dataclass of settings, as every method's
    module = ep.value.split(":")[0]
    return m, source_hash(module_files(module))


@functools.lru_cache(maxsize=1)
def _plugins() -> tuple[dict, dict]:
    """(methods, errors) of the installed plugins: name -> Method, name -> why it is set aside."""
    found, errors, seen = {}, {}, {}
    for ep in _entry_points(GROUP):
        dist = _describe(ep)
        seen.setdefault(ep.name, []).append(dist)
        try:
            m, digest = _load(ep)
            found.setdefault(ep.name, []).append(dataclasses.replace(m, origin=dist, source_hash=digest,
                                                                     run=_as_plugin(m, dist)))
        except Exception as exc:  # a broken plugin is the user's: one line, the built-ins unharmed
            text = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
            errors[ep.name] = f"plugin method {ep.name!r} ({dist}) cannot be used: {type(exc).__name__}: {text}"
    usable = {}
    for name, dists in seen.items():
        if len(dists) > 1:   # two packages claim one name: neither is used, both are named
            errors[name] = (f"plugin method {name!r} cannot be used: {len(dists)} installed packages register it "
                            f"({'; '.join(dists)}); uninstall all but one")
        elif name in found:
            usable[name] = found[name][0]
    return usable, errors


def _as_plugin(m: Method, dist: str):
    """The plugin's run, with any exception it raises (other than bad input and interrupts) turned
    into a PluginError that names the plugin, its distribution and where it was raised."""
    def run(*args, **kwargs):
        try:
            return m.run(*args, **kwargs)
        except (InputError, KeyboardInterrupt, PluginError):
            raise
        except Exception as exc:
            frame = traceback.extract_tb(exc.__traceback__)[-1]
            text = str(exc).strip().splitlines()[0] if str(exc).strip() else ""
            if isinstance(exc, ContractError):
                what = f"breaks the method interface: {text}"
            else:
                what = (f"failed: {type(exc).__name__}{': ' + text if text else ''} (at "
                        f"{Path(frame.filename).name}:{frame.lineno}, in {frame.name})")
            err = PluginError(f"plugin method {m.name!r} ({dist}) {what}")
            err.trace = "".join(traceback.format_exception(exc))
            raise err from exc
    return run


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
