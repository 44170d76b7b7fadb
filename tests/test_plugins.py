"""A user's own method: the entry-point group expansion.methods, the worked Rusanov plugin, and
plugins that are broken (the user's problem, one line; the built-in methods unharmed)."""
from pathlib import Path

import numpy as np
import pytest

import expansion
from expansion.methods import registry as methods
from expansion.methods.plugin import grid_method
from expansion.cli import main
from expansion.core.problem import Problem
from expansion.core.scene import Scene

RUSANOV = Path(__file__).resolve().parents[1] / "examples" / "plugins" / "rusanov"


class _Dist:
    name, version = "expansion-rusanov", "0.1.0"


class _EntryPoint:
    """What importlib.metadata hands the registry: a name, where it points, its distribution."""

    def __init__(self, name, load, dist=_Dist()):
        self.name, self.value, self._load, self.dist = name, f"{name}_module:METHOD", load, dist

    def load(self):
        return self._load()


@pytest.fixture
def plugins(monkeypatch):
    """Install entry points: plugins({name: loader}); the registry forgets them afterwards."""
    monkeypatch.syspath_prepend(str(RUSANOV))

    def install(table):
        eps = [_EntryPoint(name, load) for name, load in table.items()]
        monkeypatch.setattr(methods, "_entry_points", lambda group: eps if group == methods.GROUP else [])
        methods._plugins.cache_clear()

    yield install
    methods._plugins.cache_clear()


def _rusanov():
    import expansion_rusanov
    return expansion_rusanov


def test_the_rusanov_solver_conserves_mass_momentum_and_energy_to_round_off(plugins):
    mod = _rusanov()
    s = mod.RusanovSolver(Problem(24), mod.Params())
    U = s.init()
    totals = U.sum(axis=(1, 2))
    for _ in range(60):
        U, _ = s.advance(U, s.max_dt(U))
    assert s.check(U) is None
    after = U.sum(axis=(1, 2))
    assert abs(after[0] - totals[0]) <= 1e-13 * totals[0] and abs(after[3] - totals[3]) <= 1e-13 * totals[3]
    assert np.abs(after[1:3]).max() <= 1e-12 * totals[0]
    assert s._K(U)["K"] > 0                          # the gas is moving


def test_a_plugin_method_runs_like_a_built_in_one_and_names_its_origin(plugins, tmp_path, capsys):
    plugins({"rusanov": lambda: _rusanov().METHOD})
    rec = expansion.run("rusanov", 24, out=tmp_path / "r")
    m = rec.meta
    assert m["status"] == "ok" and m["origin"] == "expansion-rusanov 0.1.0" and m["K_max"] > 0
    assert np.ptp(rec["E"]) <= 1e-13 * rec["E"][0]
    assert expansion.api.finished(tmp_path / "r", "rusanov", Scene.table1()) is not None   # reused
    code = main(["run", "rusanov", "--n", "24", "--compare", "--cfl", "0.5", "--out", str(tmp_path / "c")])
    out, err = capsys.readouterr()
    assert code == 0 and "Rusanov n = 24" in out and err == ""
    assert main(["methods"]) == 0
    assert "rusanov   expansion-rusanov 0.1.0" in capsys.readouterr().out


def test_a_plugin_run_resumes_from_its_checkpoint_and_its_reuse_depends_on_its_version(plugins, tmp_path):
    import json

    from expansion.api import Interrupted, checkpoint_file
    plugins({"rusanov": lambda: _rusanov().METHOD})
    scene = Scene.table1().with_(checkpoint_every=4.0)
    whole = expansion.run("rusanov", 24, scene=scene, out=tmp_path / "whole")

    def stop_halfway(t, total):
        if t >= 10.0:
            raise KeyboardInterrupt

    with pytest.raises(Interrupted):
        expansion.run("rusanov", 24, scene=scene, out=tmp_path / "cut", progress=stop_halfway)
    assert checkpoint_file(tmp_path / "cut").exists() and not (tmp_path / "cut").exists()
    resumed = expansion.run("rusanov", 24, scene=scene, out=tmp_path / "cut", resume=True)
    assert resumed.meta["status"] == "ok" and not checkpoint_file(tmp_path / "cut").exists()
    for col in whole.columns:                 # the grid loop is deterministic: the same history, bit for bit
        np.testing.assert_array_equal(resumed[col], whole[col])
    # another version of the plugin does not reuse this one's results
    summary = tmp_path / "whole" / "summary.json"
    meta = json.loads(summary.read_text())
    assert expansion.api.finished(tmp_path / "whole", "rusanov", scene) is not None
    summary.write_text(json.dumps(dict(meta, origin="expansion-rusanov 0.2.0")))
    assert expansion.api.finished(tmp_path / "whole", "rusanov", scene) is None


def test_a_broken_plugin_is_one_line_and_the_built_ins_keep_working(plugins, tmp_path, capsys):
    def fails():
        raise ImportError("No module named 'scipy_special_thing'")

    plugins({"broken": fails, "notamethod": lambda: 42})
    code = main(["run", "broken", "--n", "12", "--out", str(tmp_path / "b")])
    err = capsys.readouterr().err
    assert code == 2 and len(err.strip().splitlines()) == 1
    assert "plugin method 'broken' (expansion-rusanov 0.1.0) cannot be used: ImportError" in err
    assert not (tmp_path / "b").exists()
    assert main(["run", "notamethod", "--n", "12", "--out", str(tmp_path / "n")]) == 2
    assert "not an expansion Method" in capsys.readouterr().err
    assert expansion.run("euler", 12, scene=Scene.table1().with_(t_end=2.0), save=False).meta["status"] == "ok"
    main(["methods"])
    listing = capsys.readouterr().out
    assert "euler" in listing and "broken: plugin method 'broken'" in listing


def test_a_plugin_whose_state_turns_nan_stops_as_unstable_with_its_history(plugins, tmp_path, capsys):
    mod = _rusanov()

    class Poisoned(mod.RusanovSolver):
        def advance(self, U, dt):
            U, n = super().advance(U, dt)
            if self.calls > 3:
                U = U.copy()
                U[3, 0, 0] = np.nan
            self.calls += 1
            return U, n

        def check(self, U):
            return None                               # the user's own check misses it: the guard does not

    Poisoned.calls = 0
    bad = grid_method("poisoned", "Poisoned", mod.Params, Poisoned, "NaN after a few steps")
    plugins({"poisoned": lambda: bad})
    code = main(["run", "poisoned", "--n", "12", "--out", str(tmp_path / "p")])
    err = capsys.readouterr().err
    assert code == 3 and "non-finite" in err


def test_a_plugin_has_table1_rows_and_bench_points(plugins, tmp_path, monkeypatch):
    plugins({"rusanov": lambda: _rusanov().METHOD})
    from expansion.studies import table1
    from expansion.studies.bench import report as bench_report
    from expansion.studies.bench import sweep as bench_sweep
    rows = table1.rows(quick=True, methods=("rusanov", "euler"))
    assert {r["method"] for r in rows} == {"rusanov", "euler"}
    assert [r["n"] for r in rows if r["method"] == "rusanov"] == [12, 24, 48]
    done = table1.run_table(root=str(tmp_path), quick=True, jobs=1, methods=("rusanov",))
    assert len(done) == 3 and all(r["meta"]["origin"] == "expansion-rusanov 0.1.0" for r in done)
    assert "| Rusanov | 48^2 |" in (tmp_path / "table1.md").read_text()
    pts = bench_sweep.sweep_points(quick=True, methods=("rusanov",))
    assert pts and {p["method"] for p in pts} == {"rusanov"} and max(p["n"] for p in pts) == 48
    assert bench_sweep.label_of("rusanov") == "Rusanov"
    rows, _ = bench_sweep.run_sweep(tmp_path, points=pts[:2])
    assert [r["method"] for r in rows] == ["rusanov", "rusanov"] and all(r["status"] == "ok" for r in rows)
    assert "| Rusanov |" in "\n".join(bench_report.pareto_table(rows, "err_hist", 0.001))


def test_a_plugin_has_envelope_rows(plugins, tmp_path):
    plugins({"rusanov": lambda: _rusanov().METHOD})
    from expansion.studies import envelope
    got = envelope.rows(methods=("rusanov",))
    assert {r["method"] for r in got} == {"rusanov"}
    assert {r["kind"] for r in got} == {"first-min", "10tau", "riemann", "free-expansion"}
    small = [r for r in got if r["n"] <= 24]
    import unittest.mock as mock
    with mock.patch.object(envelope, "rows", lambda full=False, methods=(): [dict(r) for r in small]):
        text = envelope.run_envelope(root=str(tmp_path), jobs=1, methods=("rusanov",)).read_text()
    assert "| rusanov | 24 | 10tau/ran | ok |" in text
