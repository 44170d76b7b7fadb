"""Pictures of runs: PNGs written beside a Record (atomically, like its files).

``mesh_png``: a Lagrangian mesh, zones shaded in two tones only to tell
neighbours apart (the paper's Figs. 1 and 3, left).
"""
from __future__ import annotations

from pathlib import Path

import numpy as np


def _pyplot():
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


def save_png(fig, path: Path) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name("." + path.name + ".tmp.png")
    fig.savefig(tmp, dpi=120, bbox_inches="tight")
    tmp.replace(path)
    return path


def mesh_png(X: np.ndarray, L: float, path: Path, title: str) -> Path:
    """Draw the periodic quadrilateral mesh with node positions X (n, n, 2)."""
    from matplotlib.collections import PolyCollection
    from .methods.lagrange import Mesh
    plt = _pyplot()
    n = X.shape[0]
    C = Mesh(n, L).corners(X)                        # (4, n, n, 2)
    polys = np.moveaxis(C, 0, 2).reshape(n * n, 4, 2)
    i, j = np.meshgrid(np.arange(n), np.arange(n), indexing="ij")
    tone = ((i + j) % 2).ravel()
    fig, ax = plt.subplots(figsize=(6, 6))
    ax.add_collection(PolyCollection(polys, facecolors=np.where(tone[:, None], [0.55, 0.7, 0.9], [0.9, 0.93, 1.0]),
                                     edgecolors="k", linewidths=0.4))
    ax.set_xlim(-L / 2, L / 2 + L / n)
    ax.set_ylim(-L / 2, L / 2 + L / n)
    ax.set_aspect("equal")
    ax.set_xlabel("x")
    ax.set_ylabel("y")
    ax.set_title(title)
    try:
        return save_png(fig, path)
    finally:
        plt.close(fig)


def record_images(record, scene, folder: Path) -> list[Path]:
    """The PNGs the scene asks for (``scene.images``), from the record's snapshots."""
    out = []
    if "mesh" in scene.images:
        meta = record.meta
        for key, X in record.snapshots.items():
            if key.startswith("X_") and X.ndim == 3:
                when = "final" if key == "X_final" else f"t = {key[3:]}"
                t = meta.get("t_end") if key == "X_final" else float(key[3:])
                title = (f"{meta['method']} n = {meta['n']}, {when}" + (f" (t = {t:.4g})" if key == "X_final" and t else "")
                         + f", viscosity {meta.get('viscosity')}, hourglass {meta.get('hourglass')}")
                out.append(mesh_png(X, meta["L"], folder / f"mesh-{key[2:]}.png", title))
    return out
