"""The method interface keeps the promises of docs/writing-a-method.md, tried with the probe plugin
(tests/plugins/expansion_probe.py): observers at sample times only, the drift guard for every
method, any picklable state checkpointed, name clashes refused, a plugin's failure named as its own
and confined to its rows, a misnamed column refused, reuse keyed on the plugin's own code, E0 = 0."""
import importlib
import json
import shutil
import sys
from pathlib import Path

import numpy as np
import pytest

import expansion
from expansion.api import Interrupted, checkpoint_file
from expansion.cli import main
from expansion.core.errors import PluginError
from expansion.core.scene import Scene
from expansion.methods import registry

HERE = Path(__file__).resolve().parent
RUSANOV = HERE.parents[0] / "examples" / "plugins" / "rusanov"
PROBE = HERE / "plugins" / "expansion_probe.py"


class _Dist:
    def __init__(self, name="expansion-probe", version="0.1.0"):
        self.name, self.version = name, version


class _EntryPoint:
    def __init__(self, name, attr, dist=None, module="expansion_probe"):
        self.name, self.value, self.dist, self._attr, self._module = name, f"{module}:{attr}", dist or _Dist(), attr, module

    def load(self):
        return getattr(importlib.import_module(self._module), self._attr)


@pytest.fixture
def probe(monkeypatch, tmp_path):
    """Install probe entry points: probe({name: attr} or a list of _EntryPoint); the module is a copy
    in tmp_path (a test may edit it); the registry forgets them afterwards."""
    home = tmp_path / "plugin"
    home.mkdir()
    shutil.copy(PROBE, home / PROBE.name)
    monkeypatch.syspath_prepend(str(RUSANOV))
    monkeypatch.syspath_prepend(str(home))
    sys.modules.pop("expansion_probe", None)

    def install(table):
        eps = [_EntryPoint(n, a) for n, a in table.items()] if isinstance(table, dict) else list(table)
        monkeypatch.setattr(registry, "_entry_points", lambda group: eps if group == registry.GROUP else [])
        registry._plugins.cache_clear()
        return importlib.import_module("expansion_probe")

    install.home = home
    yield install
    registry._plugins.cache_clear()
    sys.modules.pop("expansion_probe", None)


def test_the_solver_contract_is_a_protocol_and_a_missing_member_is_named_at_load(probe):
    from expansion.methods import protocols
    from expansion.methods.plugin import grid_method
    assert set(protocols.members(protocols.SteppingSolver)) == {"observers", "init", "check", "energy", "max_dt",
                                                               "advance"}
    assert "advance_to" in protocols.members(protocols.LoopOwningSolver)
    mod = probe({})

    class NoEnergy:
        def init(self): ...
        def max_dt(self, s): ...
        def advance(self, s, dt): ...
        def check(self, s): ...

    with pytest.raises(TypeError, match="lacks energy"):
        grid_method("x", "X", mod.Params, NoEnergy, "no energy")
    assert isinstance(mod.Probe.__new__(mod.Probe), protocols.Solver) is False   # observers come with __init__
    assert protocols.missing(protocols.SteppingSolver, mod.Probe, attributes=False) == []


def test_observers_and_energy_are_called_at_sample_times_only(probe):
    mod = probe({"probe": "PROBE"})
    mod.CALLS.clear()
    rec = expansion.run("probe", 24, scene=Scene.table1().with_(sample_every_tau=1 / 20), save=False)
    m = rec.meta
    assert m["status"] == "ok" and m["steps"] > 2 * m["samples_taken"]        # steps between the samples
    assert mod.CALLS["member", "advance"] == m["steps"]
    # each observer once per sample, never per step; energy() twice a sample: the loop's guard, and the
    # probe's own energy observer (U = E - K) calls it once more
    assert mod.CALLS["observer", "K"] == mod.CALLS["observer", "energy"] == m["samples_taken"]
    assert mod.CALLS["member", "energy"] == 2 * m["samples_taken"]


def test_the_drift_guard_stops_a_leaking_plugin_and_its_bound_can_be_set(probe, tmp_path, capsys):
    probe({"leaky": "LEAKY"})
    code = main(["run", "leaky", "--n", "12", "--out", str(tmp_path / "a")])
    err = capsys.readouterr().err
    assert code == 3 and "energy drift" in err and "exceeds 0.02" in err
    meta = json.loads((tmp_path / "a" / "summary.json").read_text())
    assert meta["status"] == "unstable" and 0.02 < meta["energy_drift"] < 0.03
    code = main(["run", "leaky", "--n", "12", "--max-drift", "0.9", "--out", str(tmp_path / "b")])
    meta = json.loads((tmp_path / "b" / "summary.json").read_text())
    assert code == 0 and meta["status"] == "ok" and meta["energy_drift"] > 0.1     # recorded, not a stop
    assert main(["run", "leaky", "--n", "12", "--max-drift", "-1", "--out", str(tmp_path / "c")]) == 2


def test_an_object_state_is_checkpointed_and_a_resume_continues_it_bit_for_bit(probe, tmp_path):
    probe({"object": "OBJECT"})
    scene = Scene.table1().with_(checkpoint_every=4.0)
    whole = expansion.run("object", 16, scene=scene, out=tmp_path / "whole")

    def stop_halfway(t, total):
        if t >= 10.0:
            raise KeyboardInterrupt

    with pytest.raises(Interrupted, match=r"checkpoint .* at t = 8"):   # it says where, not "no checkpoint yet"
        expansion.run("object", 16, scene=scene, out=tmp_path / "cut", progress=stop_halfway)
    resumed = expansion.run("object", 16, scene=scene, out=tmp_path / "cut", resume=True)
    assert resumed.meta["status"] == "ok" and not checkpoint_file(tmp_path / "cut").exists()
    for col in whole.columns:
        np.testing.assert_array_equal(resumed[col], whole[col])


def test_a_state_that_cannot_be_pickled_is_refused_at_the_first_checkpoint_in_one_line(probe, tmp_path, capsys):
    probe({"unpicklable": "UNPICKLABLE"})
    code = main(["run", "unpicklable", "--n", "12", "--checkpoint-every", "4", "--out", str(tmp_path / "u")])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 1 and len(err) == 1
    assert "plugin method 'unpicklable' (expansion-probe 0.1.0) breaks the method interface" in err[0]
    assert "cannot be pickled" in err[0] and not (tmp_path / "u").exists()


def test_two_plugins_of_one_name_are_both_named_and_neither_is_used(probe, tmp_path, capsys):
    probe([_EntryPoint("probe", "PROBE", _Dist("expansion-probe", "0.1.0")),
           _EntryPoint("probe", "ZERO", _Dist("another-probe", "2.0"))])
    assert main(["methods"]) == 0
    listing = capsys.readouterr().out
    assert "broken: plugin method 'probe' cannot be used: 2 installed packages register it" in listing
    assert "expansion-probe 0.1.0" in listing and "another-probe 2.0" in listing
    assert "\nprobe " not in listing
    assert main(["run", "probe", "--n", "12", "--out", str(tmp_path / "p")]) == 2
    assert "another-probe 2.0" in capsys.readouterr().err


def test_a_plugins_exception_names_the_plugin_and_the_traceback_is_there_on_request(probe, tmp_path, capsys):
    probe({"broken": "BROKEN"})
    code = main(["run", "broken", "--n", "12", "--out", str(tmp_path / "b")])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 1 and len(err) == 1 and "internal error" not in err[0] and "please report" not in err[0]
    assert "plugin method 'broken' (expansion-probe 0.1.0) failed: ZeroDivisionError" in err[0]
    assert "expansion_probe.py:" in err[0] and "--traceback" in err[0]
    assert main(["run", "broken", "--n", "12", "--out", str(tmp_path / "b"), "--traceback"]) == 1
    err = capsys.readouterr().err
    assert "Traceback (most recent call last)" in err and "left / left" in err
    with pytest.raises(PluginError, match="broken"):        # the Python API raises it, traceback and all
        expansion.run("broken", 12, save=False)


def test_a_plugins_failure_fails_its_rows_only_and_the_study_writes_its_tables(probe, tmp_path, capsys):
    probe({"probe": "PROBE", "broken": "BROKEN"})
    code = main(["table1", "--quick", "--jobs", "1", "--methods", "probe,broken", "--root", str(tmp_path)])
    captured = capsys.readouterr()
    assert code == 1 and "3 of 6 rows failed" in captured.err
    table = (tmp_path / "table1.md").read_text()
    assert table.count("| failed |") == 3 and table.count("| ok |") == 3
    code = main(["stress", "--part", "envelope", "--jobs", "1", "--methods", "broken", "--root", str(tmp_path)])
    assert code == 1 and "failed" in (tmp_path / "stress" / "ENVELOPE.md").read_text()


def test_a_misnamed_column_is_an_error_that_lists_the_known_ones(probe, tmp_path, capsys):
    probe({"misnamed": "MISNAMED"})
    scene = Scene.reference().with_(t_end=1.0)
    with pytest.raises(PluginError, match=r"the mass observer returned the columns 'M'; mass has the columns 'mass'"):
        expansion.run("misnamed", 12, scene=scene, save=False)


def test_a_plugins_reuse_key_holds_a_hash_of_its_own_files(probe, tmp_path):
    probe({"probe": "PROBE"})
    expansion.run("probe", 12, out=tmp_path / "r")
    assert expansion.api.finished(tmp_path / "r", "probe", Scene.table1()) is not None
    src = probe.home / "expansion_probe.py"
    src.write_text(src.read_text() + "\n# an edit, no version bump\n")
    registry._plugins.cache_clear()
    assert expansion.api.finished(tmp_path / "r", "probe", Scene.table1()) is None


def test_a_method_whose_initial_energy_is_zero_runs_and_its_drift_is_absolute(probe):
    probe({"zero": "ZERO"})
    rec = expansion.run("zero", 12, save=False)
    assert rec.meta["status"] == "ok" and rec.meta["E0"] == 0.0
    assert rec.meta["energy_drift"] < 1e-10        # |E(t) - 0|: the conserved total, to round-off
