"""Conventional SPAM (Lucy-potential pair MD in LAMMPS) on the Table I scene.

    python examples/spam.py            # N = 64^2, about 10 s
"""
import sys

import expansion
from expansion import Scene


def main(n=64, t_end=None, save=False):
    scene = Scene.table1() if t_end is None else Scene.table1().with_(t_end=t_end)
    record = expansion.run("spam", n, scene=scene, save=save, dt=0.05)
    m = record.meta
    print(f"SPAM N = {m['N']}: t_max {m['t_max']}, K_max {m['K_max']}, t_min {m['t_min']}, K_min {m['K_min']}, "
          f"energy drift {m['energy_drift']:.2g}")
    return record


if __name__ == "__main__":
    main(*(int(a) for a in sys.argv[1:2]))
