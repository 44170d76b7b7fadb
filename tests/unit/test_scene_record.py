import os

import numpy as np
import pytest

from expansion.core.record import Record
from expansion.core.scene import Scene


def test_named_scenes():
    assert Scene.named("table1").stop == "first-min"
    assert Scene.named("figures").snapshots_tau == (0.125, 0.25, 0.5, 1.0, 2.0)
    assert Scene.named("free-expansion").problem == "free-expansion"
    with pytest.raises(ValueError):
        Scene.named("nope")


def test_t_end_switches_stop_rule():
    s = Scene.table1().with_(t_end=12.0)
    assert s.stop == "t-end" and s.end_time(100.0) == 12.0
    assert Scene.table1().end_time(60.8) == pytest.approx(3 * 60.8)


@pytest.mark.parametrize("kw", [dict(stop="never"), dict(quantities=("K", "colour")), dict(t_end=-1.0),
                                dict(sample_every_tau=0.0)])
def test_bad_scene(kw):
    with pytest.raises(ValueError):
        Scene(name="x", **kw)


def test_record_round_trip(tmp_path):
    rec = Record({"t": np.array([0.0, 0.5]), "K": np.array([0.0, 1.0 / 3])},
                 {"method": "spam", "n": 4, "bad": float("nan"), "arr": np.arange(2)},
                 {0.0: np.ones((3, 2)), 0.1 + 0.2: np.zeros((3, 2))})
    rec.save(tmp_path)
    back = Record.load(tmp_path)
    assert back["K"][1] == 1.0 / 3  # %.17g round-trips doubles exactly
    assert back.meta["bad"] is None and back.meta["arr"] == [0, 1]
    assert list(back.snapshots) == [0.0, 0.1 + 0.2]          # time -> positions, the times exact
    np.testing.assert_array_equal(back.snapshots[0.0], np.ones((3, 2)))
    np.savez(tmp_path / "snapshots.npz", X_t0=np.ones((3, 2)), **{"X_t12.5": np.zeros((3, 2))}, X_final=np.ones((3, 2)))
    assert list(Record.load(tmp_path).snapshots) == [0.0, 12.5, float("inf")]   # a file of the earlier layout
    assert sorted(os.listdir(tmp_path)) == ["history.csv", "snapshots.npz", "summary.json"]


def test_a_result_names_the_commit_read_when_its_run_was_planned(tmp_path, monkeypatch):
    # a commit made while a run ran (a long run beside a developer) must not stamp that run: the
    # commit is read with the code's hash when the run is planned
    import functools
    import json
    import expansion
    from expansion.core import provenance
    now = dict(commit="planned", dirty=False)
    monkeypatch.setattr(provenance, "git", functools.lru_cache(maxsize=1)(lambda: dict(now)))

    def commit_meanwhile(t, total):
        now["commit"] = "committed meanwhile"

    scene = Scene.table1().with_(t_end=3.0)
    expansion.run("euler", 12, scene=scene, out=tmp_path / "r", progress=commit_meanwhile)
    assert now["commit"] == "committed meanwhile"
    assert json.loads((tmp_path / "r" / "summary.json").read_text())["code"]["commit"] == "planned"
