"""The K cadence of the particle runs: every 4th sample, and every sample around K's turns."""
import json
import math

import numpy as np
import pytest

from expansion.core import diagnostics as dg
from expansion.core.thinning import Thinning


def _K(t):
    """A Table I-like K(t): a rise to a maximum, a fall to a minimum, a rise again."""
    return 100.0 * math.sin(t) ** 2 * math.exp(-0.3 * t) + 0.01 * t


def _run(every, times, K=_K, pause_at=None):
    """Offer the samples at ``times`` as a run does; with ``pause_at``, checkpoint there (JSON round
    trip of the rows and the state) and continue in a new Thinning."""
    th = Thinning(every, evaluate=lambda state: K(state))
    for i, t in enumerate(times):
        if i == pause_at:
            rows, state = json.loads(json.dumps(th.rows)), json.loads(json.dumps(th.state()))
            th = Thinning(every, evaluate=lambda state: K(state))
            th.restore(rows, state)
        row = {"t": t, "E": -t}
        if th.next_is_coarse():
            th.add(dict(row, K=K(t)))
        else:
            th.add(row, state=t)
    th.flush()
    return th


def _extrema(rows):
    return dg.first_extrema([r["t"] for r in rows], [r["K"] for r in rows])


TIMES = np.arange(0.0, 4.0, 0.01)


def test_every_sample_is_kept_at_a_cadence_of_one():
    th = _run(1, TIMES)
    assert [r["t"] for r in th.rows] == list(TIMES) and th.evaluations == 0


def test_the_kept_samples_give_the_extrema_of_every_sample_for_a_fraction_of_the_evaluations():
    full, thin = _run(1, TIMES), _run(4, TIMES)
    a, b = _extrema(full.rows), _extrema(thin.rows)
    assert a["max_confirmed"] and a["min_confirmed"]
    assert a == b                                            # the same numbers, not close ones
    kept = {r["t"]: r for r in thin.rows}
    assert all(kept[t] == r for r in full.rows for t in [r["t"]] if t in kept)   # a subset, same values
    assert [r["t"] for r in thin.rows] == sorted(kept)       # in time order
    assert len(thin.rows) < 0.4 * len(TIMES)
    coarse = math.ceil(len(TIMES) / 4)
    assert len(thin.rows) == coarse + thin.evaluations      # held samples count only when evaluated


def test_both_spans_around_each_turn_are_kept_whole():
    thin = _run(4, TIMES)
    t = np.array([r["t"] for r in thin.rows])
    Ks = np.array([_K(x) for x in TIMES])
    for i in range(1, len(TIMES) - 1):                      # every local extremum of the samples ...
        if (Ks[i] - Ks[i - 1]) * (Ks[i + 1] - Ks[i]) < 0:
            for j in (i - 1, i, i + 1):                      # ... is kept with its neighbours
                assert np.any(np.isclose(t, TIMES[j], rtol=0, atol=1e-12))


def test_a_turn_shorter_than_the_coarse_spacing_is_missed():
    # the documented limit: a spike between two coarse samples never shows in them
    spike = lambda t: _K(t) + (1e3 if abs(t - 0.41) < 1e-9 else 0.0)
    full, thin = _run(1, TIMES, K=spike), _run(4, TIMES, K=spike)
    assert _extrema(full.rows)["t_max"] != pytest.approx(_extrema(thin.rows)["t_max"])


def test_a_checkpoint_in_between_changes_nothing():
    plain = _run(4, TIMES)
    for pause in (1, 37, 38, 39, 40, 157):                  # between coarse samples and on them
        resumed = _run(4, TIMES, pause_at=pause)
        assert resumed.rows == plain.rows


def test_the_stop_rule_sees_the_newest_coarse_sample_before_it_is_kept():
    th = Thinning(4, evaluate=lambda s: 0.0)
    th.add({"t": 0.0, "K": 1.0})
    assert th.rows == [] and th.known() == [{"t": 0.0, "K": 1.0}]


def test_a_cadence_must_be_a_whole_number_of_samples():
    for bad in (0, -1, 1.5):
        with pytest.raises(ValueError, match="whole number"):
            Thinning(bad)
