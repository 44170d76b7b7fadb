"""Every drawing of the package: PNGs written atomically, from Records and plain arrays.

Imports only the core layer (and matplotlib, loaded on first use: it is heavy and a run that draws
nothing never pays for it). Each function builds one figure, saves it, closes it and returns the
path (tests look at the figure itself, caught on its way to :func:`save_png`).
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from expansion.core.kernels import grid_fields
from expansion.core.mesh import Mesh
from expansion.core.record import atomic_write, nearest

def _pyplot():
    import matplotlib   # deferred: heavy, and only drawing needs it
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


def save_png(fig, path: Path) -> Path:
    """Write ``fig`` to ``path`` atomically and close it."""
    path = Path(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        return atomic_write(path, lambda f: fig.savefig(f, format="png", dpi=120, bbox_inches="tight"), binary=True)
    finally:
        _pyplot().close(fig)


def _square(ax, L, title=None, ylabel=True):
    ax.set_xlim(-L / 2, L / 2)
    ax.set_ylim(-L / 2, L / 2)
    ax.set_aspect("equal")
    ax.set_xlabel("x")
    if ylabel:
        ax.set_ylabel("y")
    else:
        ax.tick_params(labelleft=False)
    if title:
        ax.set_title(title)


def _mesh_polygons(X: np.ndarray, L: float) -> np.ndarray:
    """Zone quadrilaterals (P, 4, 2) of the periodic mesh with nodes X (n, n, 2), each with its
    periodic copies that reach into the box [-L/2, L/2)^2."""
    n = X.shape[0]
    C = Mesh(n, L).corners(X)                                  # (4, n, n, 2), unwrapped across the seam
    polys = np.moveaxis(C, 0, 2).reshape(n * n, 4, 2)
    copies = [polys + np.array([a * L, b * L]) for a in (-1, 0, 1) for b in (-1, 0, 1)]
    allp = np.concatenate(copies)
    lo, hi = allp.min(axis=1), allp.max(axis=1)
    inside = np.all(hi > -L / 2, axis=1) & np.all(lo < L / 2, axis=1)
    return allp[inside]


def _draw_mesh(ax, X, L, lw=0.4):
    from matplotlib.collections import PolyCollection
    polys = _mesh_polygons(X, L)
    n = X.shape[0]
    tone = np.tile(((np.arange(n)[:, None] + np.arange(n)[None, :]) % 2).ravel(), 9)[:len(polys)]
    ax.add_collection(PolyCollection(polys, facecolors=np.where(tone[:, None], [0.55, 0.7, 0.9], [0.9, 0.93, 1.0]),
                                     edgecolors="k", linewidths=lw))
    return polys


def mesh_png(X: np.ndarray, L: float, path: Path, title: str) -> Path:
    """The periodic quadrilateral mesh with nodes X (n, n, 2), clipped to the box, zones in two tones
    only to tell neighbours apart (the paper's Figs. 1 and 3, left)."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(6, 6))
    _draw_mesh(ax, X, L)
    _square(ax, L, title)
    return save_png(fig, path)


def lattice_png(x: np.ndarray, L: float, path: Path, title: str) -> Path:
    """Particle positions x (N, 2) in the box (the paper's Fig. 3, right)."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(6, 6))
    ax.scatter(x[:, 0], x[:, 1], s=1.5, c="k", linewidths=0)
    _square(ax, L, title)
    return save_png(fig, path)


def snapshot_panels(snaps: dict, L: float, taus, title: str, path: Path) -> Path:
    """One panel per time in ``taus`` (units of tau = L): particle positions (N, 2) or mesh nodes
    (n, n, 2) from ``snaps`` (time -> array), the nearest stored time for each (Figs. 2, 4, 6).
    Only the first panel carries the y axis labels, so neighbours do not crowd."""
    plt = _pyplot()
    keys = [nearest(snaps, tau * L)[0] for tau in taus] if snaps else []
    fig, axes = plt.subplots(1, max(1, len(keys)), figsize=(3.0 * max(1, len(keys)), 3.4), squeeze=False)
    for i, (ax, k) in enumerate(zip(axes[0], keys)):
        X = snaps[k]
        if X.ndim == 3:
            _draw_mesh(ax, X, L, lw=0.2)
        else:
            x = (X[:, :2] + L / 2) % L - L / 2
            ax.scatter(x[:, 0], x[:, 1], s=0.6, c="k", linewidths=0)
        _square(ax, L, f"t/tau = {k / L:.3g}", ylabel=(i == 0))
    fig.suptitle(title)
    fig.tight_layout()
    return save_png(fig, path)


def histories(curves, title: str, path: Path, per_mass: bool = False, x_over_L: bool = False,
              reference=None) -> Path:
    """K(t) of several runs on one plot. ``curves``: (label, t, K, L, M) tuples; ``per_mass``
    divides K by the total mass M, ``x_over_L`` plots against t/L (then the methods and sizes
    compare). ``reference``: optional (s, k, k_err) of the continuum K/M against t/L, drawn as a band."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(7.5, 4.8))
    if reference is not None:
        s, k, err = reference
        ax.fill_between(s, k - err, k + err, color="0.75", lw=0)
        ax.plot(s, k, color="k", lw=1.2, ls="--", label="continuum (fv, extrapolated)")
    for label, t, K, L, M in curves:
        x = np.asarray(t) / L if x_over_L else np.asarray(t)
        y = np.asarray(K) / M if per_mass else np.asarray(K)
        ax.plot(x, y, label=label)
    ax.set_xlabel("t / L  (t / tau)" if x_over_L else "t")
    ax.set_ylabel("K / M  (hydrodynamic kinetic energy per unit mass)" if per_mass
                  else "K  (hydrodynamic kinetic energy)")
    ax.set_title(title)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    return save_png(fig, path)


def riemann_profiles(series, exact_profile, path: Path, title: str) -> Path:
    """rho, u and P against x/L, each method's y-averaged profile beside the exact solution.
    ``series``: (label, {name: (x, values)}, L) per run; ``exact_profile``: (x/L, rho, u, P)."""
    plt = _pyplot()
    fig, axes = plt.subplots(1, 3, figsize=(15, 4.2))
    s, *ex = exact_profile
    for ax, name, e in zip(axes, ("rho", "u", "P"), ex):
        ax.plot(s, e, color="k", lw=1.6, label="exact")
        for label, prof, L in series:
            if name in prof:
                x, q = prof[name]
                ax.plot(np.asarray(x) / L, q, lw=0.9, label=label)
        ax.set_xlabel("x / L")
        ax.set_title(name)
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=7)
    fig.suptitle(title)
    fig.tight_layout()
    return save_png(fig, path)


def entropy_histories(curves, expected: float, path: Path, title: str) -> Path:
    """S/N(t) - S/N(0) against t/tau for several runs, with the expected rise (ln 4) as a line.
    ``curves``: (label, t, S, L)."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(7.5, 4.8))
    ax.axhline(expected, color="k", ls="--", lw=1.2, label=f"ln 4 = {expected:.4f}")
    for label, t, S, L in curves:
        ax.plot(np.asarray(t) / L, np.asarray(S) - S[0], label=label)
    ax.set_xlabel("t / tau")
    ax.set_ylabel("S/N - S/N(0)  (coarse-grained entropy per unit mass)")
    ax.set_title(title)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    return save_png(fig, path)


def density_surfaces(snaps: dict, L: float, times, path: Path, h: float) -> Path:
    """Smoothed density rho(x, y) = sum_j w(|r - r_j|) on the unit grid at the snapshots nearest
    each (name, time) in ``times`` (Fig. 8)."""
    plt = _pyplot()
    ng = int(round(L))
    fig = plt.figure(figsize=(11, 5))
    c = (np.arange(ng) + 0.5) * L / ng - L / 2
    Xg, Yg = np.meshgrid(c, c, indexing="ij")
    for k, (name, t) in enumerate(times):
        key, x = nearest(snaps, t)
        rho, _, _ = grid_fields(x, np.zeros_like(x), L, ng, h)
        ax = fig.add_subplot(1, 2, k + 1, projection="3d")
        ax.plot_surface(Xg, Yg, rho, cmap="viridis", linewidth=0, rstride=2, cstride=2)
        ax.set_title(f"{name}: t = {key:.4g}")
        ax.set_xlabel("x")
        ax.set_ylabel("y")
        ax.set_zlabel("rho")
    return save_png(fig, path)


def pareto(series, front, targets, band, path: Path, title: str) -> Path:
    """Wall time against error, one panel per metric. ``series``: metric -> list of (label, colour,
    errors, walls); ``front``: metric -> (errors, walls) of the Pareto front; ``band``: metric ->
    the reference's own uncertainty (shaded: errors below it are not resolved)."""
    plt = _pyplot()
    metrics = list(series)
    fig, axes = plt.subplots(1, len(metrics), figsize=(6 * len(metrics), 5), sharey=True, squeeze=False)
    markers = ["o", "s", "^", "D", "v", "P"]
    for ax, metric in zip(axes[0], metrics):
        for k, (label, colour, errs, walls) in enumerate(series[metric]):
            ax.plot(errs, walls, marker=markers[k % len(markers)], ms=4, color=colour, lw=1, alpha=0.85, label=label)
        fe, fw = front[metric]
        if fe:
            xs, ys = [fe[0]], [fw[0]]
            for e, w in zip(fe[1:], fw[1:]):
                xs += [xs[-1], e]
                ys += [w, w]
            ax.plot(xs, ys, "k--", lw=1.2, label="Pareto front")
        for t in targets:
            ax.axvline(t, color="grey", ls=":", lw=0.8)
        if band.get(metric):
            ax.axvspan(1e-5, band[metric], color="grey", alpha=0.15, label="below the reference's uncertainty")
        ax.set_xscale("log")
        ax.set_yscale("log")
        every = [e for _, _, errs, _ in series[metric] for e in errs if e > 0 and math.isfinite(e)]
        ax.set_xlim(left=min([0.5 * min(targets)] + [0.5 * min(every)] if every else [0.001]))
        ax.set_xlabel(metric)
        ax.grid(True, which="both", alpha=0.2)
    axes[0][0].set_ylabel("wall time per run, s")
    axes[0][0].legend(fontsize=6, ncol=2, loc="lower left")
    fig.suptitle(title)
    fig.tight_layout()
    return save_png(fig, path)


def record_images(record, scene, folder: Path) -> list[Path]:
    """The PNGs the scene asks for (``scene.images``) from a Record's snapshots, beside its files."""
    meta, out = record.meta, []
    if "snapshots" in scene.images and record.snapshots and next(iter(record.snapshots.values())).ndim == 2:
        out.append(snapshot_panels(record.snapshots, meta["L"], scene.snapshots_tau,
                                   f"{meta['method']}, {scene.name}, n = {meta['n']}", Path(folder) / "snapshots.png"))
    if "mesh" in scene.images:
        ends = (("t0", min(record.snapshots)), ("final", max(record.snapshots))) if record.snapshots else ()
        for key, t in ends:
            X = record.snapshots[t]
            if X.ndim != 3 or (key == "final" and t == 0.0):
                continue
            when = f"t = {t:.4g} (final)" if key == "final" else "t = 0"
            title = f"{meta['method']} n = {meta['n']}, {when}, viscosity {meta.get('viscosity')}, " \
                    f"hourglass {meta.get('hourglass')}"
            out.append(mesh_png(X, meta["L"], Path(folder) / f"mesh-{key}.png", title))
    return out


def failure_png(hist: list, z: dict, L: float, path: Path) -> Path:
    """The Lagrange failure study's figure (:mod:`expansion.studies.lagrange_failure`): the failing
    zone ``z`` on the mesh 60 steps before and at the failure, its e(t), and the pressure, viscous
    and hourglass parts of its change of e over its last 40 steps (``hist``: per step t, X, e, de,
    de_q, de_hg)."""
    plt = _pyplot()
    n = hist[-1]["X"].shape[0]
    i, j = z["zone"]
    fig, axes = plt.subplots(1, 4, figsize=(19, 4.6))
    cx, cy = z["centre"]
    half = max(4.0, 2.0 * max(z["edges"]))
    for ax, frame, label in ((axes[0], hist[max(0, len(hist) - 60)], "60 steps before"), (axes[1], hist[-1], "at the failure")):
        _draw_mesh(ax, frame["X"], L, lw=0.6)
        C = Mesh(n, L).corners(frame["X"])[:, i, j]
        ax.fill(C[:, 0], C[:, 1], color="tab:red", alpha=0.7)
        ax.set_xlim(cx - half, cx + half)
        ax.set_ylim(cy - half, cy + half)
        ax.set_aspect("equal")
        ax.set_title(f"zone {z['zone']} {label}, t = {frame['t']:.4g}")
        ax.set_xlabel("x")
        ax.set_ylabel("y")
    t = np.array([h["t"] for h in hist])
    axes[2].plot(t, [h["e"][i, j] for h in hist], "k")
    axes[2].axhline(0, color="0.6", lw=0.8)
    axes[2].set_xlabel("t")
    axes[2].set_ylabel("e of the zone (energy per unit mass)")
    axes[2].set_title("its internal energy")
    last = hist[-40:]
    de, dq, dh = (np.array([h[k][i, j] for h in last]) for k in ("de", "de_q", "de_hg"))
    steps = np.arange(len(last)) - len(last) + 1
    axes[3].plot(steps, de - dq - dh, ".-", label="pressure work", lw=1)
    axes[3].plot(steps, dq, ".-", label="viscous heating", lw=1)
    axes[3].plot(steps, dh, ".-", label="hourglass heating", lw=1)
    axes[3].set_yscale("symlog", linthresh=1e-5)
    axes[3].set_xlabel("step, counted back from the failure")
    axes[3].set_ylabel("change of e in the step")
    axes[3].set_title("what changes it, over its last 40 steps")
    axes[3].legend(fontsize=8)
    fig.tight_layout()
    return save_png(fig, path)


def onset_png(series: dict, path: Path) -> Path:
    """The disorder study's figure: onset t/L against the box side L, one line per variant
    (``series``: variant -> [(L, t_onset / L)])."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(6.5, 4.5))
    for label, pts in series.items():
        pts = sorted(pts)
        ax.plot([p[0] for p in pts], [p[1] for p in pts], "o-", label=label)
    ax.set_xscale("log", base=2)
    ax.set_xlabel("box side L")
    ax.set_ylabel("onset of disorder, t / L (t / tau)")
    ax.set_title("K_particles - K above 3% of K_particles")
    ax.legend(fontsize=8)
    return save_png(fig, path)


def convergence_png(series: dict, reference: dict | None, path: Path) -> Path:
    """K_max/M and t_max/L against 1/L, one line of points per method (``series``: label ->
    [(1/L, K_max/M, t_max/L)]), with the continuum's values (``reference``: the shipped reference's
    extrema, value and err) as a band at 1/L = 0."""
    plt = _pyplot()
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.5))
    for k, (ax, key, name) in enumerate(((axes[0], "K_max_M", "K_max / M"), (axes[1], "t_max_L", "t_max / L"))):
        for label, pts in series.items():
            pts = sorted(pts)
            ax.plot([p[0] for p in pts], [p[1 + k] for p in pts], "o-", ms=4, label=label)
        if reference and reference.get(key, {}).get("value") is not None:
            v, e = reference[key]["value"], reference[key].get("err") or 0.0
            ax.axhspan(v - e, v + e, color="0.8", lw=0)
            ax.axhline(v, color="k", ls="--", lw=1, label="continuum")
        ax.set_xlim(left=0)
        ax.set_xlabel("1 / L  (L: box side)")
        ax.set_ylabel(name + ("  (energy per unit mass)" if k == 0 else "  (time / tau)"))
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=7)
    fig.suptitle("The first maximum against 1/L: each method's approach to the continuum")
    return save_png(fig, path)
