"""Lagrange: the moving quadrilateral mesh with and without its controls (the paper's Fig. 1).

    python examples/lagrange.py        # V = 12^2 to t = tau, meshes as PNGs in results/examples/
"""
import sys

import expansion
from expansion import Scene


def main(n=12, t_end=None, save=True):
    t_end = float(n) if t_end is None else t_end          # one sound traversal time, tau = L = n
    scene = Scene.table1().with_(t_end=t_end, images=("mesh",) if save else ())
    for controls in (False, True):
        rec = expansion.run("lagrange", n, scene=scene, save=save, controls=controls,
                            out=f"results/examples/lagrange-n{n}-{'controls' if controls else 'no-controls'}")
        print(f"controls {'on ' if controls else 'off'}: hourglass energy / K at t = {t_end:g}: "
              f"{rec['E_hg'][-1] / rec['K'][-1]:.3g}, energy drift {rec.meta['energy_drift']:.1e}")


if __name__ == "__main__":
    main(*(int(a) for a in sys.argv[1:2]))
