"""The reference's Richardson extrapolation, the bench's errors and its Pareto selection, on synthetic histories."""
import math

import numpy as np
import pytest

from expansion.core.record import Record
from expansion.studies import reference_study as rs
from expansion.studies.bench import report as bench_report
from expansion.studies.bench import sweep as bench_sweep

F = lambda s: 0.1 * np.sin(np.pi * s / 1.6) ** 2 + 0.01 * s   # a smooth K/M(t/L) with a maximum at s = 0.8
G = lambda s: -0.3 * np.sin(np.pi * s)


def _level(n, p=2.0, extra=0.0, M=100.0):
    """A Record sampled at uneven steps, K/M(s) = F(s) + G(s) / n^p + extra * G(s) / n^(p+1)."""
    L = float(n)
    m = min(n, 256)
    s = np.unique(np.concatenate([np.linspace(0, 1.0, 3 * m + 1), np.linspace(0, 1.0, 2 * m + 3)]))
    k = F(s) + G(s) / n ** p + extra * G(s) / n ** (p + 1)
    return Record({"t": s * L, "K": M * k}, dict(L=L, M=M, n=n))


def test_richardson_recovers_the_limit_and_the_order():
    recs = [_level(n) for n in (16, 32, 64, 128)]
    ref = rs.build(recs)
    assert ref["history_order"] == pytest.approx(2.0, abs=1e-3)
    assert np.max(np.abs(ref["k"] - F(ref["s"]))) < 1e-6 * np.max(F(ref["s"]))
    assert ref["history_err"] < 1e-5          # the estimates agree: a pure n^-2 error


def test_the_uncertainty_band_covers_a_higher_order_error():
    recs = [_level(n, extra=30.0) for n in (16, 32, 64, 128)]
    ref = rs.build(recs)
    miss = np.abs(ref["k"] - F(ref["s"]))
    assert np.all(miss <= ref["k_err"] + 1e-12)                 # the spread of estimates covers the truth
    assert 0 < ref["history_err"] < 0.01


def test_extrema_are_extrapolated_with_their_own_order():
    recs = [_level(n) for n in (16, 32, 64, 128)]
    e = rs.build(recs)["extrema"]
    s = np.linspace(0, 1, 200001)
    assert e["K_max_M"]["value"] == pytest.approx(np.max(F(s)), rel=1e-6)
    assert e["t_max_L"]["value"] == pytest.approx(s[np.argmax(F(s))], abs=2e-4)


def _reference():
    s = np.arange(0, 1.0 + 1e-9, 1 / 200)
    fine = np.linspace(0, 1, 2000001)
    i = int(np.argmax(F(fine)))
    return dict(s=s, k=F(s), k_err=np.full_like(s, 1e-5), extrema=dict(t_max_L=fine[i], K_max_M=float(F(fine[i])),
                t_min_L=None, K_min_M=None), extrema_err=dict(t_max_L=1e-4, K_max_M=1e-5, t_min_L=None, K_min_M=None), early_err=1e-5,
                history_err=1e-4, levels=[1, 2, 3], scheme="synthetic")


def test_errors_against_the_reference():
    ref = _reference()
    exact = _level(10 ** 6)                       # G / n^2 negligible
    e = bench_sweep.errors(exact, ref)
    assert e["err_hist"] < 1e-7 and e["err_kmax"] < 1e-7      # the cubic through the reference points, 1/200 apart
    high = Record({"t": exact.t, "K": 1.05 * exact["K"]}, exact.meta)
    assert bench_sweep.errors(high, ref)["err_hist"] == pytest.approx(0.05 * np.max(F(exact.t / 1e6)) / np.max(F(ref["s"][ref["s"] <= 0.9])), rel=1e-3)
    short = Record({"t": exact.t[exact.t < 0.5e6], "K": exact["K"][exact.t < 0.5e6]}, exact.meta)
    assert math.isnan(bench_sweep.errors(short, ref)["err_hist"])   # ends before the window: not measurable


def _row(method, setting, n, wall, err):
    return dict(method=method, setting=setting, n=n, wall_s=wall, err_hist=err, err_kmax=err, status="ok")


def test_cheapest_front_and_extrapolation():
    rows = [_row("euler", "a", n, 0.01 * n ** 2, 3.0 / n) for n in (12, 24, 48, 96)] \
        + [_row("spam", "b", n, 0.001 * n ** 2, 0.1 + 1.0 / n) for n in (16, 32, 64)]
    assert bench_sweep.cheapest(rows, 0.05)["n"] == 96
    assert bench_sweep.cheapest(rows, 0.05, method="spam") is None
    assert bench_sweep.cheapest(rows, 0.5)["method"] == "spam"          # cheapest at a loose target
    front = bench_sweep.pareto_front(rows)
    walls = [r["wall_s"] for r in front]
    errs = [r["err_hist"] for r in front]
    assert walls == sorted(walls) and errs == sorted(errs, reverse=True)
    # err = 3/n, wall = 0.01 n^2  ->  err = 0.3 wall^-1/2: 1% at wall = 900 s
    ex = bench_report.extrapolated_wall(rows, "euler", 0.01, "err_hist")
    assert ex["wall_s"] == pytest.approx(900.0, rel=1e-9) and ex["slope"] == pytest.approx(-0.5)
    assert bench_report.extrapolated_wall(rows, "spam", 0.01, "err_hist") is None   # levels off at 0.1


def test_the_time_step_rule_picks_the_largest_dt_that_passes_at_every_size():
    from expansion.studies.bench.defaults import chosen
    rows = [dict(method=m, n=n, dt=dt, cadence="tau/200", status="ok", worst_ratio=r)
            for m, n, dt, r in [("a", 64, 0.05, 0.0), ("a", 64, 0.2, 0.9), ("a", 64, 0.3, 1.2),
                                ("a", 128, 0.05, 0.0), ("a", 128, 0.2, 0.5), ("a", 128, 0.3, 0.4),
                                ("b", 64, 0.05, 0.0), ("b", 64, 0.2, 1.01)]]
    assert chosen(rows) == {"a": 0.2, "b": 0.05}      # the ratio is already shift / allowed: the rule is <= 1
    rows[1]["status"] = "unstable"
    assert chosen(rows)["a"] == 0.05


def test_the_cfl_rule_keeps_a_stable_step_above_the_chosen_one():
    from expansion.studies.bench.defaults import chosen_cfl
    rows = [dict(n=n, cfl=c, status=s, worst_ratio=r)
            for n, c, s, r in [(48, 0.15, "ok", 0.0), (48, 0.3, "ok", 0.1), (48, 0.6, "ok", 0.5), (48, 0.8, "ok", 0.9),
                               (96, 0.15, "ok", 0.0), (96, 0.3, "ok", 0.2), (96, 0.6, "ok", 0.7), (96, 0.8, "ok", 0.95),
                               (48, 1.2, "ok", 0.9), (96, 1.2, "unstable", None)]]
    assert chosen_cfl(rows) == 0.6                    # 0.8 passes, but the next one tried fails at 96
    rows[-1].update(status="ok", worst_ratio=1.5)      # 1.2 runs but misses the rule: 0.8 has a stable step above it
    assert chosen_cfl(rows) == 0.8
    rows[6]["worst_ratio"] = 1.01                      # 0.6 misses at 96: not chosen even though 0.8 passes
    assert chosen_cfl(rows) == 0.8
    for r in rows:
        if r["cfl"] == 0.3:
            r["status"] = "unstable"
    assert chosen_cfl(rows) == 0.8


def test_without_a_coarser_order_the_uncertainty_is_the_whole_correction():
    # The finest triple converges at order 1, the coarser one erratically (order ~0.1): the coarser
    # pair extrapolated with the finest triple's own order reproduces the estimate exactly, so it
    # cannot be the uncertainty; the correction itself is.
    v = [0.33248, 0.33613, 0.33687, 0.33756, 0.337905]
    r = rs.richardson_ladder(v)
    assert r["order"] == pytest.approx(1.0, abs=0.01) and not 0.3 <= r["order_prev"] <= 6.0
    assert r["asymptotic"] and r["err"] == pytest.approx(abs(r["value"] - v[-1]), rel=1e-12)
    assert r["err"] > 1e-4
    three = rs.richardson_ladder(v[-3:])                              # three levels: no coarser triple at all
    assert three["err"] == pytest.approx(abs(three["value"] - v[-1]), rel=1e-12)
    steady = rs.richardson_ladder([1 + 2.0 ** -k for k in range(4)])  # a steady order 1 in four levels: exact
    assert steady["value"] == pytest.approx(1.0, abs=1e-12) and steady["err"] < 1e-12


def _partial(rec, s_end):
    """The first part of a level's history, as an unfinished level's checkpoint holds it."""
    keep = rec.t / rec.meta["L"] <= s_end
    return Record({k: v[keep] for k, v in rec.columns.items()},
                  dict(rec.meta, status="partial", t_end=float(rec.t[keep][-1]), steps=int(keep.sum())))


def test_an_unfinished_finest_level_gives_the_extrema_its_history_covers():
    full = [_level(n, extra=30.0) for n in (16, 32, 64, 128)]
    alone = rs.build(full)
    ref = rs.build(full + [_partial(_level(256, extra=30.0), 0.95)])   # the maximum (s = 0.8) is confirmed by 0.93
    assert ref["levels"] == [16, 32, 64, 128] and [p["n"] for p in ref["partial"]] == [256]
    late, early = ref["s"] > rs.WINDOW, ref["s"] <= rs.EARLY
    window = (ref["s"] > rs.EARLY) & (ref["s"] <= rs.WINDOW)
    assert np.array_equal(ref["k"][late], alone["k"][late]) and np.array_equal(ref["k_err"][late], alone["k_err"][late])
    assert ref["early_sizes"] == [16, 32, 64, 128, 256] and alone["early_sizes"] == [16, 32, 64, 128]
    assert ref["history_sizes"] == [16, 32, 64, 128, 256] and alone["history_sizes"] == [16, 32, 64, 128]
    for part in (early, window):                        # both gain the fifth level: nearer the truth
        truth = F(ref["s"][part])
        assert np.max(np.abs(ref["k"][part] - truth)) < np.max(np.abs(alone["k"][part] - truth))
        assert np.all(np.abs(ref["k"][part] - truth) <= ref["k_err"][part] + 1e-12)
    assert ref["history_err"] < alone["history_err"]
    e = ref["extrema"]["K_max_M"]
    assert e["sizes"] == [16, 32, 64, 128, 256] and e["levels"][-1] != alone["extrema"]["K_max_M"]["levels"][-1]
    s = np.linspace(0, 1, 200001)
    assert abs(e["value"] - np.max(F(s))) <= e["err"] + 1e-12
    soon = rs.build(full + [_partial(_level(256, extra=30.0), 0.9)])   # not yet confirmed: the finished levels alone
    assert soon["extrema"]["K_max_M"]["sizes"] == [16, 32, 64, 128]
    assert soon["history_sizes"] == [16, 32, 64, 128]                  # nor does it cover the window yet
    assert np.array_equal(soon["k"][~early], alone["k"][~early])
    assert soon["extrema"]["K_max_M"]["value"] == alone["extrema"]["K_max_M"]["value"]
    short = rs.build(full + [_partial(_level(256, extra=30.0), 0.2)])  # not even the early part
    assert short["early_sizes"] == [16, 32, 64, 128] and np.array_equal(short["k"], alone["k"])
    with pytest.raises(rs.InputError, match="finest"):
        rs.build([full[0], _partial(full[1], 0.95)] + full[2:])
    with pytest.raises(rs.InputError, match="three finished"):
        rs.build(full[:2] + [_partial(full[2], 0.95)])


def test_an_unfinished_level_gives_an_extremum_only_with_its_whole_fit_window():
    s = np.linspace(0, 1, 4001)
    k = 0.1 * np.exp(-((s - 0.5) / 0.03) ** 2) + 0.01                   # K has fallen 5% by s = 0.507
    rec = Record({"t": s * 100.0, "K": k * 7.0}, dict(L=100.0, M=7.0, n=100))
    whole = rs.level_extrema(rec)["t_max_L"]
    assert whole == pytest.approx(0.5, abs=1e-3)
    assert rs.level_extrema(_partial(rec, 0.5 + rs.FIT_WINDOW - 0.01))["t_max_L"] is None
    assert rs.level_extrema(_partial(rec, 0.5 + rs.FIT_WINDOW + 0.01))["t_max_L"] == whole


def test_the_early_history_is_extrapolated_with_its_own_order():
    # third order before s ~ 0.4 (the shocks), first order after: the whole curve's observed order is
    # the late one, which would over-correct the early part; that part gets its own
    def level(n):
        rec = _level(n)
        s = rec.t / rec.meta["L"]
        w = 1.0 / (1.0 + np.exp((s - 0.4) / 0.005))
        return Record({"t": rec.t, "K": rec.meta["M"] * (F(s) + w * G(s) / n ** 3 + (1 - w) * G(s) / n)}, rec.meta)
    ref = rs.build([level(n) for n in (16, 32, 64, 128)])
    early = ref["s"] <= rs.EARLY
    assert ref["history_order"] == pytest.approx(1.0, abs=0.05) and ref["early_order"] == pytest.approx(3.0, abs=0.05)
    assert np.max(np.abs(ref["k"][early] - F(ref["s"][early]))) < 1e-7
    assert ref["early_err"] < 1e-5 < ref["history_err"]

