"""`expansion bench` end to end on tiny sizes: sweep, reuse, report, bad input."""
import csv
import json
import subprocess
import sys

import numpy as np
import pytest

import expansion.api as api
from expansion.api import checkpoint_file, run
from expansion.core import provenance
from expansion.core.errors import InputError
from expansion.core.scene import Scene
from expansion.studies import reference_study
from expansion.studies.bench import advise as advise_mod
from expansion.studies.bench import report as bench_report
from expansion.studies.bench import main as bench_main
from expansion.studies.bench import sweep as bench_sweep


@pytest.fixture(scope="module")
def tiny_reference():
    """A rough continuum from fv at 8, 16, 32, 64 (seconds): the same pipeline as the shipped one."""
    recs = [run("fv", n, scene=Scene.reference(), save=False) for n in (8, 16, 32, 64)]
    ref = reference_study.build(recs)
    meta = reference_study.provenance_of(ref, recs)
    return dict(s=ref["s"], k=ref["k"], k_err=ref["k_err"], extrema={k: v["value"] for k, v in meta["extrema"].items()},
                extrema_err={k: v["err"] for k, v in meta["extrema"].items()}, history_err=meta["history_err"],
                early_err=meta["early_err"],
                levels=meta["levels"], scheme=meta["scheme"])


POINTS = [dict(method="euler", n=8, params={}, setting="eta 0.05 rkl2"),
          dict(method="euler", n=16, params={}, setting="eta 0.05 rkl2"),
          dict(method="fv", n=16, params={}, setting="cfl 0.8")]


def test_sweep_writes_points_with_provenance_and_reuses_them(tmp_path, tiny_reference, monkeypatch):
    rows, ref = bench_sweep.run_sweep(tmp_path, reference_data=tiny_reference, points=POINTS)
    assert [r["reused"] for r in rows] == [False] * 3
    assert 0 < rows[1]["err_hist"] < rows[0]["err_hist"]          # the finer Euler run is nearer the continuum
    with open(tmp_path / "bench" / "bench.csv") as f:
        stored = list(csv.DictReader(f))
    assert len(stored) == 3 and all(r["numpy"] and r["cpu"] and r["threads"] == "1" and r["code"] for r in stored)
    summary = json.loads((bench_sweep.point_folder(tmp_path, POINTS[0]) / "summary.json").read_text())
    assert bench_sweep.point_folder(tmp_path, POINTS[0]).name == "euler-0.05-n8"
    assert summary["machine"]["cores"] and summary["load1_at_start"] >= 0 and summary["quantities"] == ["K"]
    again, _ = bench_sweep.run_sweep(tmp_path, reference_data=tiny_reference, points=POINTS)
    assert [r["reused"] for r in again] == [True] * 3
    assert [r["err_hist"] for r in again] == [r["err_hist"] for r in rows]
    one, _ = bench_sweep.run_sweep(tmp_path, reference_data=tiny_reference, points=POINTS, rerun=("fv",))
    assert [r["reused"] for r in one] == [True, True, False] and one[2]["err_hist"] == rows[2]["err_hist"]
    with pytest.raises(InputError, match="unknown method"):
        bench_sweep.run_sweep(tmp_path, reference_data=tiny_reference, points=POINTS, rerun=("nope",))
    # after a code change the points are stale: rerun by default, reused (and scored again) with stale
    monkeypatch.setattr(provenance, "code_hash", lambda: "another version")
    assert api.finished(bench_sweep.point_folder(tmp_path, POINTS[0]), "euler", bench_sweep.bench_scene()) is None
    old, _ = bench_sweep.run_sweep(tmp_path, reference_data=tiny_reference, points=POINTS, stale=True)
    assert [r["reused"] for r in old] == [True] * 3 and all(r["commit"] for r in old)
    assert [r["err_hist"] for r in old] == [r["err_hist"] for r in rows]
    monkeypatch.undo()
    monkeypatch.setattr(bench_report, "load_reference", lambda: tiny_reference)
    text = bench_main.write_report(tmp_path).read_text()
    assert "Cheapest run at each target: history error" in text and "| winner |" in text
    assert "| reference's uncertainty |" in text and "| fv |" in text
    assert "`make benchmarks`" in text and (tmp_path / "bench" / "pareto.png").stat().st_size > 1000
    monkeypatch.setattr(advise_mod, "load_reference", lambda: tiny_reference)
    best = min((r for r in rows if r["err_hist"] <= 0.5), key=lambda r: r["wall_s"])
    assert f"--n {best['n']}" in advise_mod.advise(tmp_path, 0.5)
    assert "no measured run reached" in advise_mod.advise(tmp_path, 1e-9)


def test_cli_bench_report_without_results_is_one_line(tmp_path):
    out = subprocess.run([sys.executable, "-m", "expansion.cli", "bench", "--report-only", "--root", str(tmp_path)],
                         capture_output=True, text=True)
    assert out.returncode == 2 and out.stderr.count("\n") == 1 and "bench.csv is missing" in out.stderr
    assert not (tmp_path / "bench").exists()
    out = subprocess.run([sys.executable, "-m", "expansion.cli", "bench", "--part", "nonsense"],
                         capture_output=True, text=True)
    assert out.returncode == 2 and out.stderr.count("\n") == 1
    out = subprocess.run([sys.executable, "-m", "expansion.cli", "bench", "--part", "per-step",   # the suite's now
                          "--root", str(tmp_path)], capture_output=True, text=True)
    assert out.returncode == 2 and out.stderr.count("\n") == 1 and "per-step" in out.stderr
    assert not (tmp_path / "bench").exists()


def test_an_interrupted_reference_level_continues_from_its_checkpoint(tmp_path, said):
    # a level stopped part-way (Ctrl-C here) must not start again, nor lose its checkpoint:
    # `expansion reference` resumes it, and the grid loop is deterministic, so the resumed
    # history is the uninterrupted one bit for bit
    n = 8
    folder = reference_study.level_folder(tmp_path, n)

    def stop_halfway(t, total):
        if t >= 0.5 * n:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run("fv", n, scene=Scene.reference().with_(checkpoint_every=n / reference_study.CHECKPOINTS), out=folder,
            progress=stop_halfway)
    ck = checkpoint_file(folder)
    assert ck.exists() and not folder.exists()
    # --partial reads what the checkpoint holds and runs nothing: the first samples of the same history
    (part,) = reference_study.run_ladder(tmp_path, levels=(n,), partial=True)
    assert part.meta["status"] == "partial" and 0.3 * n < part.meta["t_end"] < n and ck.exists()
    assert part.t[-1] == pytest.approx(part.meta["t_end"], rel=1e-9) and any("unfinished" in s for s in said())
    (rec,) = reference_study.run_ladder(tmp_path, levels=(n,))
    assert any("resuming fv n = 8 from its checkpoint" in s for s in said())
    whole = run("fv", n, scene=Scene.reference(), save=False)
    assert np.array_equal(rec.t, whole.t) and np.array_equal(rec["K"], whole["K"])
    m = len(part.t)
    assert np.array_equal(part.t, whole.t[:m]) and np.array_equal(part["K"], whole["K"][:m])
    assert not ck.exists()
    assert reference_study.run_ladder(tmp_path, levels=(16,), partial=True) == []
    assert "neither finished nor a checkpoint" in said()[-1]


def test_the_reference_ticker_logs_progress_at_its_interval_with_what_is_left(said):
    """A long level logs a line per interval: where it is, and the wall time its rate leaves."""
    now = [0.0]
    tick = reference_study.Ticker("reference: fv n = 8", every=600.0, clock=lambda: now[0])
    tick(100.0, 1000.0)                    # the first call only starts the clock
    now[0] = 300.0
    tick(130.0, 1000.0)                    # inside the interval: quiet
    assert said() == []
    now[0] = 3600.0
    tick(460.0, 1000.0)                    # 360 time units in an hour: 540 left is 1.5 h
    assert said() == ["reference: fv n = 8: t = 460 of 1000 (46.0%), about 1.5 h to go"]
    now[0] = 3700.0
    tick(470.0, 1000.0)
    assert len(said()) == 1


@pytest.mark.lammps
def test_the_cadence_measurement_reads_runs_with_k_at_every_sample(tmp_path):
    # the Table I scene keeps K at every 4th sample and around its turns; the defaults bench takes
    # its coarser cadences from every sample, so it runs the Table I scene with k_every 1, in
    # folders of its own (never the Table I rows')
    from expansion.studies.bench import defaults
    rows = defaults.particle_defaults(sizes=(16,), dts=(0.2, 0.3), seeds=(7,), root=tmp_path)
    assert len(rows) == 2 * 2 * 3 and {r["cadence"] for r in rows} == {"tau/200", "tau/100", "tau/50"}
    assert not (tmp_path / "table1").exists()
    summaries = [json.loads(p.read_text()) for p in (tmp_path / "table1-every-sample").glob("*/summary.json")]
    assert len(summaries) == 2 * 3                     # two methods: two time steps and one nudged lattice
    assert all(s["samples_kept"] == s["samples_taken"] and s["scene_settings"]["k_every"] == 1 for s in summaries)
    for r in rows:                                     # the base run at full cadence is its own baseline
        if r["dt"] == 0.2 and r["cadence"] == "tau/200":
            assert all(r[f"err_{k}"] == 0 for k in defaults.KEYS)


def test_advise_without_a_local_bench_scales_the_shipped_front_to_this_machine(tmp_path, monkeypatch):
    # `expansion advise --error 0.02` on a fresh clone once failed ("bench.csv is missing");
    # the package ships the measured front and scales its wall times by a calibration run here
    data = tmp_path / "data"
    data.mkdir()
    rows = [dict(method="euler", setting="eta 0.05 rkl2", flags="--eta 0.05", n=48, wall_s=2.0, status="ok",
                 err_hist=0.01, err_early=0.01, err_tmax=0.01, err_kmax=0.01, err_tmin=0.01, err_kmin=0.01),
            dict(method="spam", setting="dt 0.2", flags="--dt 0.2", n=64, wall_s=1.0, status="ok",
                 err_hist=0.03, err_early=0.01, err_tmax=0.01, err_kmax=0.01, err_tmin=0.01, err_kmin=0.01)]
    bench_sweep.write_csv(data / "front.csv", rows, bench_sweep.CSV_FIELDS)
    (data / "front.json").write_text('{"machine": {"cpu": "Elsewhere CPU", "cores": 4, "node": "x"}, '
                                     '"code": {"commit": "abcdef123"}, "date": "2026-12-20", '
                                     '"calibration": {"particles": 2.0, "grids": 1.0}}')
    monkeypatch.setattr(advise_mod, "DATA", data)
    monkeypatch.setenv("EXPANSION_CACHE_DIR", str(tmp_path / "cache"))
    calls = []
    monkeypatch.setattr(advise_mod, "calibration", lambda: calls.append(1) or {"particles": 1.0, "grids": 3.0})
    root = tmp_path / "empty"
    text = advise_mod.advise(root, 0.02)
    assert "`expansion run euler --n 48 --eta 0.05`" in text and "in 6 s" in text     # 2.0 s x (3.0 / 1.0)
    assert "Elsewhere CPU" in text and "3.00 (grids)" in text and "0.50 (particles)" in text
    assert "in 0.5 s" in advise_mod.advise(root, 0.05)                                # spam: 1.0 s x (1.0 / 2.0)
    assert calls == [1]                                                               # measured once, then cached
    assert not root.exists()                                                          # nothing written in results


def test_a_target_is_ranked_only_where_the_reference_resolves_it():
    # the history's reference is uncertain to 0.59%: 5% and 3% are ranked, 2% and
    # below are not; K_min/M's 5.2%: nothing is
    rows = [dict(method="fv", setting="cfl 0.8", n=n, wall_s=w, status="ok", err_hist=e)
            for n, w, e in ((48, 1.0, 0.04), (96, 5.0, 0.025), (192, 25.0, 0.012))]
    md = bench_report.pareto_table(rows, "err_hist", 0.0059)
    fv = next(line for line in md if line.startswith("| fv |")).split(" | ")
    assert fv[1].startswith("1 s") and fv[2].startswith("5 s") and fv[3] == fv[4] == fv[5] == "not ranked"
    assert "least error" in md[0] and "1.20%" in fv[6]
    winner = next(line for line in md if line.startswith("| winner |"))
    assert winner.count("not ranked") == 3 and "**fv** 1 s" in winner
    assert next(line for line in bench_report.pareto_table(rows, "err_hist", 0.052)
                if line.startswith("| winner |")).count("not ranked") == 5
