"""The writer of a finished run: what a Record's summary says of it (:func:`summarize`) and the
files its results folder holds (:func:`store`: history, summary, snapshots, pictures, LAMMPS's log
and trajectory, then the marker that says this program wrote the folder).

The API runs a validated plan and hands the Record here; nothing in the run comes back up to it.
``pl`` is an :class:`expansion.api.Plan` (method, params, problem, scene, out, shown).
"""
from __future__ import annotations

import dataclasses
import os
import sys
from pathlib import Path

import expansion.plotting as plotting
from expansion.core import diagnostics as dg
from expansion.core import exact, folders, provenance
from expansion.core.record import Record
from expansion.core.reference import KEYS, paper_comparison
from expansion.core.scene import COLUMNS

SCHEMA = "expansion.summary/1"   # docs/outputs.md: every key of summary.json
UNITS = dict(length="Lucy range h = 6 (particles); zone width 1 (grids)", mass="particle mass m = 1",
             time="length / (maximum sound speed 1); tau = L", energy="m (length/time)^2, totals over the box")
DEFINITIONS = dict(
    K="hydrodynamic kinetic energy, fluctuations excluded (docs/physics.md 4): particles, sum over unit cells of "
      "|p(r)|^2/(2 rho(r)) dA with Lucy-smoothed rho and p; grids, sum of (1/2) m |v|^2 over the points "
      "that carry the velocity",
    K_particles="sum_i m v_i^2 / 2 over the particles, thermal fluctuations included",
    extrema="first maximum of K and the first minimum after it, refined by the parabola through the three "
            "samples around each; null when the history does not confirm it",
    M="total mass: N for particles, n^2/3.61 on the unit grid",
    energy_drift="max_t |E(t) - E(0)| / |E(0)| of the total (kinetic + internal) energy")


def summarize(record: Record, pl, wall: float, load: float) -> None:
    """Extrema, status, the paper's row, units and provenance into ``record.meta``."""
    m, p, prob, scene = pl.method, pl.params, pl.problem, pl.scene
    L = prob.box(m.layout)
    meta = dict(schema=SCHEMA, method=m.name, label=m.display(p), tag=m.tag(p), n=prob.n, N=prob.count(m.layout), L=L,
                M=prob.mass(m.layout), layout=m.layout, problem=prob.name, scene=scene.name)
    if "K" in record.columns:
        ext = dg.first_extrema(record["t"], record["K"], scene.rise)
        for kind in ("max", "min"):  # an extremum the history does not confirm is not reported
            if not ext[f"{kind}_confirmed"]:
                ext[f"t_{kind}"] = ext[f"K_{kind}"] = None
        meta.update({k: ext[k] for k in KEYS}, max_confirmed=ext["max_confirmed"], min_confirmed=ext["min_confirmed"])
    E0 = record.meta.get("E0")
    meta.update(E0=E0, E0_per_N=E0 / prob.count(m.layout) if E0 is not None else None, wall_s=wall)
    meta.update(record.meta)
    if "S" in record.columns and len(record.t) > 1:
        meta.update(dg.entropy_summary(record.t, record["S"], L))
    state = prob.state
    if state.exact_until_tau > 0 and len(record.t):
        meta["exact_error"] = _scored(record, state, L, meta["M"])
    if state.vacuum and len(record.t):
        meta.update(_vacuum(record, state, prob, m.layout, L, getattr(p, "rho_floor", None)))
    if scene.stop == "first-min" and meta["status"] == "ok" and not meta.get("min_confirmed"):
        meta["status"] = "no-minimum"
        meta["message"] = f"first minimum not confirmed by t = {record['t'][-1]:.6g}"
    paper = paper_comparison(m.reference_key(p), prob.n, scene, meta)
    if paper is not None:
        meta["paper"] = paper
    skipped = [q for q in scene.quantities if not any(c in record.columns for c in COLUMNS[q])]
    meta.update(quantities=[q for q in scene.quantities if q not in skipped], quantities_not_offered=skipped,
                params=dataclasses.asdict(p), problem_settings=dataclasses.asdict(prob),
                scene_settings=dataclasses.asdict(scene), units=UNITS,
                definitions={k: v for k, v in DEFINITIONS.items() if k != "K_particles" or "K_particles" in record.columns},
                code=dict(provenance.git(), hash=provenance.code_hash()),
                versions=dict(provenance.versions(), **m.libraries()), machine=provenance.machine(),
                load1_at_start=load, command=" ".join(sys.argv), out=pl.shown if pl.out is not None else None,
                origin=m.origin, origin_hash=m.source_hash)
    record.meta = meta


def _scored(record: Record, state, L: float, M: float) -> dict:
    """The run's errors against its state's exact answer (:mod:`expansion.core.exact`): the fields'
    L1 norms at the last field time and K(t) over the samples up to the answer's limit; what the
    method does not offer is left out."""
    out = {}
    valid = record.t <= state.exact_until_tau * L * (1 - 1e-9)
    if "K" in record.columns and valid.sum() > 1:
        out.update(exact.k_errors(state, record.t[valid], record["K"][valid], L, M))
    times = [t for t in record.fields if t <= state.exact_until_tau * L * (1 - 1e-9)]
    if times:
        out.update(exact.field_errors(state, record.fields[max(times)], max(times), L), fields_t=max(times))
    else:
        out["fields"] = "not offered"
    return out


def _vacuum(record: Record, state, prob, layout: str, L: float, floor: float | None) -> dict:
    """A run of a state with vacuum: its front against the exact rarefaction (from the early fields),
    and what a grid's floor gas adds to the state at the start, its mass and internal energy (what
    the method adds or moves during the run it tallies itself, in ``meta['vacuum']``)."""
    out = {}
    if record.fields:
        out["front"] = exact.front_errors(state, record.fields, L)
    if layout == "grid" and floor:
        mass, energy = prob.floor_gas(floor)
        M, E = prob.mass("grid"), prob.E0_per_mass() * prob.mass("grid")
        out["vacuum_added"] = dict(floor=floor, mass=mass, mass_over_M=mass / M, energy=energy, energy_over_E0=energy / E)
    return out


def store(record: Record, pl, stage: Path) -> None:
    """The record's files, its pictures, LAMMPS's log and dump, then the marker, in stage/record."""
    folder = stage / "record"
    record.save(folder)
    if pl.scene.images:
        plotting.record_images(record, pl.scene, folder)
    for name in ["log.lammps", *folders.DUMPS] + list(record.meta.get("artifacts", [])):
        if (stage / name).exists():
            os.replace(stage / name, folder / name)
    folders.write_marker(folder, dict(method=pl.method.name, n=pl.problem.n, scene=pl.scene.name,
                                      code=provenance.code_hash()))
