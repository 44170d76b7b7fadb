"""The paper's figures (``expansion figures``) into ``results/figures/``, from runs it makes or reuses.

Fig. 1: 12 x 12 Lagrangian meshes at t = tau without and with controls; Fig. 2: the free expansion,
SPAM's 16 384 particles (128^2, L = 256) at t/tau = 1/8 ... 2, and beside it every method's
coarse-grained entropy S/N(t) against ln 4 (SPAM at 128^2, the others at 64^2, the runs of
``expansion verify --scene free-expansion``, reused); Fig. 3: the initial mesh
and lattice; Figs. 4 and 6: SPAM and SPAM_M particle snapshots at t/tau = 1/8 ... 2 (N = 4096);
Fig. 5: their K(t); Fig. 7: Euler(0.10) against Lagrange at L = 48; Fig. 8: SPAM_M's density at the
first maximum and minimum of K; and a convergence plot: each method's first maximum against 1/L.
The runs live in ``results/figures/runs/<tag>-n<N>`` and are reused when finished with the same code.
"""
from __future__ import annotations

import logging
import math
from pathlib import Path

import numpy as np

import expansion.api as api
import expansion.plotting as plotting
from expansion.core import diagnostics as dg
from expansion.core.problem import Problem
from expansion.core.record import Record
from expansion.core.reference import continuum_extrema
from expansion.core.scene import Scene
from expansion.studies import table1, verify

log = logging.getLogger(__name__)

SNAP_TAU = (0.125, 0.25, 0.5, 1.0, 2.0)


def figure_run(method: str, n: int, scene: Scene, root: Path, **params) -> Record:
    """A figure's run in root/figures/runs/<tag>-n<N>, reused when finished with the same code."""
    folder = Path(root) / "figures" / "runs" / api.default_out(method, n, scene, ".", **params).name
    return api.finished(folder, method, scene, **params) or api.run(method, n, scene=scene, out=folder, **params)


def fig1_meshes(root: Path, figs: Path) -> dict:
    """Fig. 1: the 12 x 12 mesh at t = tau without and with viscosity and hourglass control."""
    made = {}
    scene = Scene.table1().with_(t_end=12.0, quantities=("K", "health"), images=("mesh",))
    for ctl, name in ((False, "no_controls"), (True, "controls")):
        rec = figure_run("lagrange", 12, scene, root, controls=ctl)
        ratio = rec["E_hg"][-1] / rec["K"][-1]
        made[f"fig1_{name}"] = plotting.mesh_png(rec.snapshots[max(rec.snapshots)], rec.meta["L"],
                                                 figs / f"fig1_mesh12_{name}.png",
                                                 f"12 x 12 at t = tau, {'with' if ctl else 'without'} controls "
                                                 f"(E_hg/K = {ratio:.2g})")
    return made


FIG2_SIZES = {"spam": 128}   # the paper's Fig. 2 size; the other methods' entropy curves at 64^2


def fig2_runs(root: Path) -> dict:
    """The free-expansion runs of Fig. 2, label -> Record (in verify's folders: one run serves both)."""
    scene = verify.scene_of("free-expansion")
    runs = {}
    for label, method, params in api.series(main_only=True):
        n = FIG2_SIZES.get(method, 64)
        folder = api.default_out(method, n, scene, root, **params)
        runs[label] = api.finished(folder, method, scene, **params) or api.run(method, n, scene=scene, out=folder,
                                                                            **params)
    return runs


def fig2_free_expansion(root: Path, figs: Path) -> dict:
    """Fig. 2: SPAM's 128^2 particles expanding fourfold, and every method's S/N(t) against ln 4."""
    runs = fig2_runs(root)
    spam = runs["SPAM"]
    curves = [(f"{label} {r.meta['n']}^2", r.t, r["S"], r.meta["L"]) for label, r in runs.items() if "S" in r.columns]
    return dict(fig2=plotting.snapshot_panels(spam.snapshots, spam.meta["L"], SNAP_TAU,
                                              f"SPAM, free expansion, N = {spam.meta['N']} (L = {spam.meta['L']:g})",
                                              figs / "fig2_free_expansion_spam.png"),
                fig2_entropy=plotting.entropy_histories(curves, math.log(4.0), figs / "fig2_entropy.png",
                                                        "Free expansion: S/N(t) - S/N(0) against ln 4"))


def fig3_initial(figs: Path) -> dict:
    """Fig. 3: the initial 48 x 48 equal-mass mesh and the 64 x 64 lattice."""
    nodes, L = Problem(48).mapped_mesh()
    X = np.stack(np.meshgrid(nodes, nodes, indexing="ij"), axis=-1)
    x, Lp = Problem(64).lattice()
    return dict(fig3_mesh=plotting.mesh_png(X, L, figs / "fig3_mesh48.png", "Initial Lagrangian mesh, 48 x 48 (equal-mass zones)"),
                fig3_lattice=plotting.lattice_png(x, Lp, figs / "fig3_lattice64.png",
                                                  "Initial particle lattice, 64 x 64 (equal-mass particles)"))


def particle_figures(root: Path, figs: Path) -> dict:
    """Figs. 4, 5, 6, 8: SPAM and SPAM_M at N = 4096 to 2 tau, snapshots at the paper's times (and, for
    SPAM_M, at its own first maximum and minimum of K, found from a first run's history)."""
    L = Problem(64).box("particles")
    scene = Scene.figures()
    spam = figure_run("spam", 64, scene, root)
    first = figure_run("spam_m", 64, scene, root)
    e = dg.first_extrema(first.t, first["K"])
    extra = tuple(t / L for t in (e["t_max"], e["t_min"]) if t is not None)
    spam_m = figure_run("spam_m", 64, scene.with_(snapshots_tau=SNAP_TAU + extra), root) if extra else first
    h = Problem(64).h
    made = dict(fig4=plotting.snapshot_panels(spam.snapshots, L, SNAP_TAU, "SPAM, N = 4096", figs / "fig4_spam_snapshots.png"),
                fig6=plotting.snapshot_panels(spam_m.snapshots, L, SNAP_TAU, "SPAM_M, N = 4096",
                                              figs / "fig6_spam_m_snapshots.png"),
                fig5=plotting.histories([(n, r.t, r["K"], L, 1.0) for n, r in (("SPAM", spam), ("SPAM_M", spam_m))],
                                        "K(t), N = 4096, 0 < t < 2 tau", figs / "fig5_ke_spam_spam_m.png"))
    if len(extra) == 2:
        made["fig8"] = plotting.density_surfaces(spam_m.snapshots, L, [("first maximum of K", e["t_max"]),
                                                                       ("first minimum of K", e["t_min"])],
                                                 figs / "fig8_density_spam_m.png", h)
    return made


def fig7_grids(root: Path, figs: Path) -> dict:
    """Fig. 7: K(t), Euler(0.10) against Lagrange, L = 48, 0 < t < 2 tau."""
    eul = figure_run("euler", 48, Scene.figures(), root, eta=0.10)
    lag = figure_run("lagrange", 48, Scene.figures(), root)
    return dict(fig7=plotting.histories([("Euler(0.10)", eul.t, eul["K"], 48.0, 1.0), ("Lagrange", lag.t, lag["K"], 48.0, 1.0)],
                                        "K(t), L = 48, 0 < t < 96", figs / "fig7_ke_euler_lagrange.png"))


def convergence(root: Path, figs: Path, reference=None) -> dict:
    """The convergence plot: each method's K_max/M and t_max/L against 1/L over its finished Table I
    rows (extended sizes too), beside the continuum reference's values and uncertainty."""
    series = {}
    for r in table1.rows(extended=True):
        f = table1.folder(root, r)
        try:
            meta = Record.load(f).meta
        except (OSError, ValueError):
            continue
        if meta.get("K_max") is None or meta.get("t_max") is None:
            continue
        series.setdefault(r["label"], []).append((1.0 / meta["L"], meta["K_max"] / meta["M"], meta["t_max"] / meta["L"]))
    if not series:
        return {}
    ref = reference if reference is not None else continuum_extrema()
    return dict(convergence=plotting.convergence_png(series, ref, figs / "convergence.png"))


def make_figures(root: str = "results") -> dict[str, Path]:
    """Every figure of the paper we regenerate, and the convergence plot, into root/figures."""
    root = Path(root)
    figs = root / "figures"
    made = {}
    for part in (lambda: fig3_initial(figs), lambda: fig1_meshes(root, figs), lambda: fig2_free_expansion(root, figs),
                 lambda: particle_figures(root, figs), lambda: fig7_grids(root, figs), lambda: convergence(root, figs)):
        for key, path in part().items():
            made[key] = path
            log.info(f"{key}: {path}")
    return made
