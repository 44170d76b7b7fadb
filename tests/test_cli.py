"""The CLI: bad input is one line and exit 2, with no result files; results when good."""
import json
import os
import subprocess
import sys

import pytest

from expansion.cli import main


def _run(args, capsys):
    code = main(args)
    out, err = capsys.readouterr()
    return code, out, err


@pytest.mark.parametrize("args", [
    ["run", "nope", "--n", "32"],
    ["run", "spam", "--n", "3"],
    ["run", "spam", "--n", "32", "--dt", "-0.1"],
    ["run", "spam", "--n", "32", "--dt", "0"],
    ["run", "spam", "--n", "abc"],
    ["run", "spam", "--n", "32", "--dt", "fast"],
    ["run", "spam", "--n", "32", "--eta", "0.1"],
    ["run", "spam", "--n", "32", "--t-end", "-5"],
    ["run", "spam", "--n", "32", "--scene", "nope"],
    ["run", "spam"],
    ["nonsense"],
])
def test_bad_input_is_one_line_exit_2_and_writes_nothing(args, tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    code, out, err = _run(args + ["--out", str(tmp_path / "r")] if args[0] == "run" else args, capsys)
    assert code == 2
    assert len(err.strip().splitlines()) == 1 and err.startswith("expansion: error:")
    assert "Traceback" not in err
    assert os.listdir(tmp_path) == []


@pytest.mark.lammps
def test_unwritable_output_folder(tmp_path, capsys):
    ro = tmp_path / "ro"
    ro.mkdir()
    (ro / "file").write_text("x")
    code, out, err = _run(["run", "spam", "--n", "16", "--out", str(ro / "file" / "r")], capsys)
    assert code == 2 and err.count("\n") == 1 and "cannot write" in err


@pytest.mark.lammps
def test_run_json_summary(tmp_path, capsys):
    code, out, err = _run(["run", "spam", "--n", "16", "--t-end", "10", "--json", "--out", str(tmp_path / "r")], capsys)
    assert code == 0
    meta = json.loads(out)
    for key in ("method", "n", "N", "L", "t_max", "K_max", "t_min", "K_min", "E0", "dt", "steps", "wall_s",
                "energy_drift", "params", "versions"):
        assert key in meta
    assert meta["N"] == 256 and meta["versions"]["lammps"]
    assert json.loads((tmp_path / "r" / "summary.json").read_text())["steps"] == meta["steps"]


@pytest.mark.lammps
def test_unstable_run_exit_3_keeps_history(tmp_path, capsys):
    code, out, err = _run(["run", "spam", "--n", "16", "--dt", "10", "--out", str(tmp_path / "r")], capsys)
    assert code == 3 and "unstable" in err and "t = " in err
    assert (tmp_path / "r" / "history.csv").exists()


def test_console_script_help():
    out = subprocess.run([sys.executable, "-m", "expansion.cli", "run", "--help"], capture_output=True, text=True)
    assert out.returncode == 0 and "--pair-style" in out.stdout and "spam" in out.stdout


@pytest.mark.lammps
def test_default_relative_results_folder(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)  # LAMMPS works in another folder; relative paths must survive it
    code, out, err = _run(["run", "spam", "--n", "16", "--t-end", "3"], capsys)
    assert code == 0, err
    assert sorted(os.listdir(tmp_path / "results" / "sinusoid" / "spam-n16")) == \
        ["history.csv", "log.lammps", "summary.json"]
    assert os.listdir(tmp_path / "results" / "sinusoid") == ["spam-n16"]  # no staging folder left


@pytest.mark.lammps
@pytest.mark.parametrize("method, n", [("spam", 4), ("spam_m", 6)])
def test_particle_box_too_small_is_bad_input(method, n, tmp_path, capsys):
    code, out, err = _run(["run", method, "--n", str(n), "--out", str(tmp_path / "r")], capsys)
    assert code == 2 and "too small" in err and err.count("\n") == 1
    assert not (tmp_path / "r").exists() and [p.name for p in tmp_path.iterdir()] == []
