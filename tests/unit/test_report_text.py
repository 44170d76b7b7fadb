"""The report's paragraphs are computed from the records they are given."""
import numpy as np

from expansion.core.problem import Problem
from expansion.core.record import Record
from expansion.studies.report import fig8_text


def test_fig8_names_the_snapshots_nearest_the_extrema_and_where_the_density_peaks():
    x, L = Problem(16).lattice()
    t = np.linspace(0.0, 2 * L, 401)
    K = 1.0 - np.cos(2 * np.pi * t / L)          # first maximum at L/2, first minimum at L
    snaps = {0.0: x, 0.49 * L: x, 1.02 * L: x}    # the snapshots nearest them are not at them
    text = fig8_text(Record(dict(t=t, K=K), dict(L=L), snaps), h=6.0)
    assert f"first maximum of K (t = {0.49 * L:.4g})" in text
    assert f"first minimum of K (t = {1.02 * L:.4g})" in text
    # the mapped lattice is densest at the centre (the sinusoid's peak): the density ratio is above 1
    ratio = float(text.split("centre holds ")[1].split(" times")[0])
    assert ratio > 1.0
