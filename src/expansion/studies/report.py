"""results/REPORT.md: the table, the extrapolation and the figures, each with a paragraph whose
numbers are read from the results, and whose verdicts are computed from those numbers (each states
the test it applies). Nothing here runs a method."""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np

import expansion.api as api
from expansion.core import diagnostics as dg
from expansion.core.kernels import grid_fields
from expansion.core.problem import Problem
from expansion.core.record import Record, atomic_write, nearest
from expansion.core.scene import Scene
from expansion.studies import figures, verify

HG_ON, HG_OFF = 0.01, 0.05   # E_hg/K below which the mesh counts as free of zero-energy modes, above which as full


def _load(root: Path, method: str, n: int, scene: Scene, **params):
    folder = Path(root) / "figures" / "runs" / api.default_out(method, n, scene, ".", **params).name
    try:
        return Record.load(folder)
    except (OSError, ValueError):
        return None


def _load_from(folder: Path):
    try:
        return Record.load(folder)
    except (OSError, ValueError):
        return None


def fig2_text(spam: Record) -> str:
    """Fig. 2's paragraph, from the run: how far the entropy has risen by tau and 2 tau."""
    m = spam.meta
    ln4 = math.log(4.0)
    return (f"N = {m['N']} particles, L = {m['L']:g}, starting as a unit lattice in the central square. The "
            f"coarse-grained entropy S/N rose by {m['dS_tau']:.3f} by tau ({m['dS_tau'] / ln4:.0%} of ln 4 = "
            f"{ln4:.3f}) and by {m['dS_2tau']:.3f} by 2 tau ({m['dS_2tau'] / ln4:.0%})"
            + ("; most of the rise within one sound traversal time, as the paper found." if m["dS_tau"] > 0.5 * ln4
               else "."))


def entropy_text(free: dict) -> str:
    """The entropy paragraph: each method's rise by tau and 2 tau against ln 4, from its run."""
    ln4 = math.log(4.0)
    parts = [f"{label} {r.meta['n']}^2: {r.meta['dS_tau']:.3f} by tau, {r.meta['dS_2tau']:.3f} by 2 tau "
             f"({r.meta['dS_2tau'] / ln4:.0%} of ln 4)" for label, r in free.items()
             if r is not None and r.meta.get("dS_2tau") is not None]
    return ("Each method's S/N(t) - S/N(0) (particles: smoothed fields with the fluctuations' e_eff; grids: their own "
            "fields, mass-weighted): " + "; ".join(parts) + ". The whole table, with each method's vacuum treatment "
            "and its front against the exact rarefaction: `expansion verify --scene free-expansion`.")


def fig1_text(off: Record, on: Record) -> str:
    fa, fb = off["E_hg"][-1] / off["K"][-1], on["E_hg"][-1] / on["K"][-1]
    works = fa > HG_OFF and fb < HG_ON
    return (f"Hourglass energy (the kinetic energy of the zones' zero-energy modes) at t = tau: {fa:.2g} of K "
            f"without controls, {fb:.2g} with them ({fa / max(fb, 1e-300):.0f} times less). Test: above {HG_OFF:g} "
            f"the modes fill the mesh, below {HG_ON:g} it is free of them; here the controls "
            + ("remove them, as in the paper." if works else "do not separate the two cases as the paper's did."))


def fluctuation_text(name: str, rec: Record) -> str:
    kp, k = rec["K_particles"][-1], rec["K"][-1]
    return (f"{name} at 2 tau: particle kinetic energy {kp:.4g}, hydrodynamic K {k:.4g}: "
            f"{(kp - k) / kp:.0%} of the particles' kinetic energy is fluctuation, not flow.")


def fig5_text(spam: Record, spam_m: Record) -> str:
    e1, e2 = dg.first_extrema(spam.t, spam["K"]), dg.first_extrema(spam_m.t, spam_m["K"])
    fmt = lambda v: "-" if v is None else f"{v:.4g}"
    return (f"First maximum: SPAM t = {fmt(e1['t_max'])}, K = {fmt(e1['K_max'])}; SPAM_M t = {fmt(e2['t_max'])}, "
            f"K = {fmt(e2['K_max'])}. First minimum: SPAM t = {fmt(e1['t_min'])}, K = {fmt(e1['K_min'])}; "
            f"SPAM_M t = {fmt(e2['t_min'])}, K = {fmt(e2['K_min'])}.")


def fig7_text(eul: Record, lag: Record) -> str:
    e1, e2 = dg.first_extrema(eul.t, eul["K"]), dg.first_extrema(lag.t, lag["K"])
    d = (e2["t_max"] - e1["t_max"]) / e1["t_max"]
    clock = "the Euler clock" if abs(d) < 0.125 else "a clock of its own"
    return (f"First maximum at t = {e1['t_max']:.4g} (Euler(0.10)) and {e2['t_max']:.4g} (Lagrange), "
            f"K = {e1['K_max']:.4g} and {e2['K_max']:.4g}. Lagrange's t_max differs from Euler's by {d:+.1%}; the "
            f"paper's Lagrange ran about 25% early. Test: within half of that (12.5%) counts as {clock!r}: ours runs on "
            f"{clock}.")


def fig8_text(rec: Record, h: float) -> str:
    """The density at the first maximum and minimum of K: the centre against the mean, where the peak is."""
    e = dg.first_extrema(rec.t, rec["K"])
    L = rec.meta["L"]
    ng = int(round(L))
    parts = []
    for name, t in (("maximum", e["t_max"]), ("minimum", e["t_min"])):
        if t is None:
            continue
        when, x = nearest(rec.snapshots, t)
        rho, _, _ = grid_fields(x, np.zeros_like(x), L, ng, h)
        centre = rho[ng // 2 - 1:ng // 2 + 1, ng // 2 - 1:ng // 2 + 1].mean()
        mean = rho.mean()
        i, j = np.unravel_index(np.argmax(rho), rho.shape)
        c = (np.array([i, j]) + 0.5) * L / ng - L / 2
        where = np.max(np.abs(c)) / (L / 2)
        parts.append(f"at the first {name} of K (t = {when:.4g}) the centre holds {centre / mean:.2f} times "
                     f"the mean density and the densest cell lies {where:.2f} of the way from the centre to the cell "
                     f"boundary ({'on the boundary side' if where > 0.5 else 'near the centre'})")
    return "The smoothed density rho(r) = sum_j w(|r - r_j|) on the unit grid: " + "; ".join(parts) + "."


def write_report(root: str = "results") -> Path:
    root = Path(root)
    parts = ["# expansion: report", "",
             "Hoover, Posch, Castillo and Hoover, J. Stat. Phys. 100 (2000) 313, reproduced by `expansion`. "
             "Every number below is read from the files in this folder; every verdict is computed from them.", ""]
    table = root / "table1.md"
    parts += ["## Table I and the continuum limit", table.read_text().split("\n", 1)[1].strip(), ""] if table.exists() \
        else ["## Table I", "", "`expansion table1` has not been run here.", ""]
    parts += ["## Figures", ""]

    def fig(name, title, text):
        if (root / "figures" / name).exists():
            parts.extend([f"### {title}", "", f"![{title}](figures/{name})", "", text, ""])

    t12 = Scene.table1().with_(t_end=12.0, quantities=("K", "health"), images=("mesh",))
    off, on = _load(root, "lagrange", 12, t12, controls=False), _load(root, "lagrange", 12, t12)
    if off and on:
        for name, ctl in (("fig1_mesh12_no_controls.png", "without"), ("fig1_mesh12_controls.png", "with")):
            fig(name, f"Fig. 1: 12 x 12 Lagrangian mesh at t = tau, {ctl} controls", fig1_text(off, on))
    scene = verify.scene_of("free-expansion")
    free = {label: _load_from(api.default_out(method, figures.FIG2_SIZES.get(method, 64), scene, root, **params))
            for label, method, params in api.series(main_only=True)}
    if free.get("SPAM") is not None:
        fig("fig2_free_expansion_spam.png", "Fig. 2: the free expansion, SPAM, t/tau = 1/8, 1/4, 1/2, 1, 2",
            fig2_text(free["SPAM"]))
        fig("fig2_entropy.png", "Fig. 2 (beside it): every method's coarse-grained entropy against ln 4", entropy_text(free))
    nodes, L = Problem(48).mapped_mesh()
    widths = np.diff(np.append(nodes, nodes[0] + L))
    fig("fig3_mesh48.png", "Fig. 3 (left): initial 48 x 48 mesh",
        f"Nodes mapped so that every zone holds the same mass 1/3.61; zone widths run from {widths.min():.3g} at the "
        f"dense centre to {widths.max():.3g} in the corners.")
    fig("fig3_lattice64.png", "Fig. 3 (right): initial 64 x 64 lattice", "The same map for particles of unit mass, L = 1.9 n.")
    spam, spam_m = _load(root, "spam", 64, Scene.figures()), None
    first = _load(root, "spam_m", 64, Scene.figures())
    if first is not None:
        e = dg.first_extrema(first.t, first["K"])
        Lp = Problem(64).box("particles")
        extra = tuple(t / Lp for t in (e["t_max"], e["t_min"]) if t is not None)
        spam_m = _load(root, "spam_m", 64, Scene.figures().with_(snapshots_tau=Scene.figures().snapshots_tau + extra)) or first
    if spam and spam_m:
        fig("fig4_spam_snapshots.png", "Fig. 4: SPAM, N = 4096, t/tau = 1/8, 1/4, 1/2, 1, 2", fluctuation_text("SPAM", spam))
        fig("fig6_spam_m_snapshots.png", "Fig. 6: SPAM_M, N = 4096, t/tau = 1/8, 1/4, 1/2, 1, 2",
            fluctuation_text("SPAM_M", spam_m))
        fig("fig5_ke_spam_spam_m.png", "Fig. 5: K(t), SPAM against SPAM_M, N = 4096", fig5_text(spam, spam_m))
        fig("fig8_density_spam_m.png", "Fig. 8: SPAM_M density at the first maximum and minimum of K",
            fig8_text(spam_m, Problem(64).h))
    eul, lag = _load(root, "euler", 48, Scene.figures(), eta=0.10), _load(root, "lagrange", 48, Scene.figures())
    if eul and lag:
        fig("fig7_ke_euler_lagrange.png", "Fig. 7: K(t), Euler(0.10) against Lagrange, L = 48", fig7_text(eul, lag))
    fig("convergence.png", "Every method at its largest size",
        "K/M against t/L (M the total mass) for each method at its largest finished Table I size; the extrapolated "
        "limits and their spread are in the table above.")
    path = root / "REPORT.md"
    atomic_write(path, lambda f: f.write("\n".join(parts) + "\n"))
    return path
