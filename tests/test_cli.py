"""The CLI: bad input is one line and exit 2, with no result files; results when good."""
import json
import os
import signal
import subprocess
import sys
import time

import numpy as np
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
    # the history up to the failure is kept, finite, and the summary says when and why
    meta = json.loads((tmp_path / "r" / "summary.json").read_text())
    hist = np.loadtxt(tmp_path / "r" / "history.csv", delimiter=",", skiprows=1, ndmin=2)
    assert meta["status"] == "unstable" and "energy drift" in meta["message"]
    assert len(hist) >= 1 and np.all(np.isfinite(hist)) and hist[-1, 0] <= meta["t_end"]


def test_console_script_help():
    out = subprocess.run([sys.executable, "-m", "expansion.cli", "run", "--help"], capture_output=True, text=True)
    assert out.returncode == 0 and "--pair-style" in out.stdout and "spam" in out.stdout


@pytest.mark.lammps
def test_default_relative_results_folder(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)  # LAMMPS works in another folder; relative paths must survive it
    code, out, err = _run(["run", "spam", "--n", "16", "--t-end", "3"], capsys)
    assert code == 0, err
    assert sorted(os.listdir(tmp_path / "results" / "table1-t3" / "spam-n16")) == \
        [".expansion-results.json", "history.csv", "log.lammps", "summary.json"]
    assert os.listdir(tmp_path / "results" / "table1-t3") == ["spam-n16"]  # no staging folder or lock left


@pytest.mark.lammps
@pytest.mark.parametrize("method, n", [("spam", 4), ("spam_m", 6)])
def test_particle_box_too_small_is_bad_input(method, n, tmp_path, capsys):
    code, out, err = _run(["run", method, "--n", str(n), "--out", str(tmp_path / "r")], capsys)
    assert code == 2 and "too small" in err and err.count("\n") == 1
    assert not (tmp_path / "r").exists() and [p.name for p in tmp_path.iterdir()] == []


# -- the program deletes only what it created ---------------------------------------------------

def _tree(root):
    return sorted(str(p.relative_to(root)) for p in root.rglob("*"))


def test_out_that_is_not_ours_is_refused_and_untouched(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "precious" / "sub").mkdir(parents=True)
    (tmp_path / "precious" / "thesis.txt").write_text("x")
    before = _tree(tmp_path)
    code, out, err = _run(["run", "euler", "--n", "12", "--out", "precious"], capsys)
    assert code == 2 and "not a results folder" in err and err.count("\n") == 1
    assert _tree(tmp_path) == before


@pytest.mark.parametrize("target", [".", ".."])
def test_working_directory_and_above_are_refused(target, tmp_path, capsys, monkeypatch):
    work = tmp_path / "work"
    work.mkdir()
    (work / "keep.txt").write_text("x")
    monkeypatch.chdir(work)
    code, out, err = _run(["run", "euler", "--n", "12", "--out", target], capsys)
    assert code == 2 and "working directory" in err
    assert _tree(tmp_path) == ["work", "work/keep.txt"]


def test_a_results_folder_is_replaced_by_renames(tmp_path, capsys):
    out = tmp_path / "r"
    assert _run(["run", "euler", "--n", "12", "--t-end", "2", "--out", str(out)], capsys)[0] == 0
    first = (out / "summary.json").read_text()
    assert _run(["run", "euler", "--n", "12", "--t-end", "3", "--out", str(out)], capsys)[0] == 0
    assert (out / "summary.json").read_text() != first
    assert sorted(p.name for p in tmp_path.iterdir()) == ["r"]   # no aside, stage or lock left


def test_a_second_run_into_a_locked_folder_says_who_holds_it(tmp_path, capsys):
    from expansion.core.folders import OutputLock
    with OutputLock(tmp_path / "r"):
        code, out, err = _run(["run", "euler", "--n", "12", "--out", str(tmp_path / "r")], capsys)
    assert code == 2 and "in use by another run (pid" in err
    assert not (tmp_path / "r").exists()


@pytest.mark.parametrize("args, message", [
    (["--t-end", "inf"], "finite"), (["--t-end", "nan"], "finite"), (["--eta", "inf"], "finite"),
    (["--checkpoint-every", "-1"], "positive"), (["--cfl", "nan"], "finite"),
])
def test_non_finite_numbers_are_refused_everywhere(args, message, tmp_path, capsys):
    code, out, err = _run(["run", "euler", "--n", "12", "--out", str(tmp_path / "a" / "r"), *args], capsys)
    assert code == 2 and message in err and list(tmp_path.iterdir()) == []


def test_a_run_too_big_for_the_machine_is_refused_before_any_folder(tmp_path, capsys):
    code, out, err = _run(["run", "spam", "--n", "1000000", "--out", str(tmp_path / "a" / "r")], capsys)
    assert code == 2 and "needs about" in err and "available" in err and list(tmp_path.iterdir()) == []


def test_more_threads_than_cores_are_refused(tmp_path, capsys):
    code, out, err = _run(["run", "spam", "--n", "32", "--threads", str(os.cpu_count() + 1),
                           "--out", str(tmp_path / "r")], capsys)
    assert code == 2 and "cores" in err and list(tmp_path.iterdir()) == []


def test_lattice_writes_files_not_folders_and_keeps_user_files(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert _run(["lattice", "--n", "8", "--out", "."], capsys)[0] == 2 and _tree(tmp_path) == []
    assert _run(["lattice", "--n", "8", "--out", "spam-n8.data"], capsys)[0] == 0
    assert _run(["lattice", "--n", "8", "--out", "spam-n8.data"], capsys)[0] == 0   # our own file: replaced
    (tmp_path / "mine.data").write_text("my data\n")
    code, out, err = _run(["lattice", "--n", "8", "--out", "mine.data"], capsys)
    assert code == 2 and (tmp_path / "mine.data").read_text() == "my data\n"
    assert _tree(tmp_path) == ["mine.data", "spam-n8.data"]


def test_a_bug_is_an_internal_error_not_a_usage_error(tmp_path, capsys, monkeypatch):
    from expansion.methods import euler

    def broken(*a, **k):
        raise TypeError("unsupported operand")
    monkeypatch.setattr(euler.solver.EulerSolver, "init", broken)
    code, out, err = _run(["run", "euler", "--n", "12", "--out", str(tmp_path / "a" / "r")], capsys)
    assert code == 1 and "internal error: TypeError" in err and "please report" in err
    assert list(tmp_path.iterdir()) == []            # nothing left behind: no folder, no stage, no lock


def test_resume_without_a_checkpoint_is_refused_in_one_line(tmp_path, capsys):
    # it once printed a note, started from t = 0 and exited 0
    code, out, err = _run(["run", "euler", "--n", "12", "--t-end", "2", "--resume", "--out", str(tmp_path / "r")],
                          capsys)
    assert code == 2 and "no checkpoint at" in err and "without --resume" in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "r").exists()


def test_bare_command_prints_usage_and_help_lists_choices(capsys):
    code, out, err = _run([], capsys)
    assert code == 0 and "usage: expansion" in out and "run" in out
    help_text = subprocess.run([sys.executable, "-m", "expansion.cli", "run", "--help"],
                               capture_output=True, text=True).stdout
    for choice in ("table|lepton", "xsph|smoothed|none", "rkl2|rk4", "none|edge|zone", "christensen|none"):
        assert choice in help_text, choice


def test_an_option_of_another_method_is_named_with_the_methods_own(capsys):
    # `run euler --dt -1` once said only "unrecognized arguments"
    code, out, err = _run(["run", "euler", "--n", "12", "--dt", "-1"], capsys)
    assert code == 2 and "euler has no option --dt; its options: --eta" in err and len(err.strip().splitlines()) == 1


def test_grid_summaries_define_only_what_they_record():
    import expansion
    from expansion.core.scene import Scene
    grid = expansion.run("euler", 12, scene=Scene.table1().with_(t_end=1.0), save=False).meta
    assert "K_particles" not in grid["definitions"] and "K" in grid["definitions"]


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_a_signal_during_the_compiled_kernels_is_an_interrupt_with_its_checkpoint(sig, tmp_path):
    # a grid run spends its time inside numba's kernels (the Lagrange ALE here, event after event); a
    # KeyboardInterrupt raised there came back as "SystemError: CPUDispatcher(<function remap>) returned a
    # result with an exception set", exit 1 (3 of 4 tries). Signals now wait for the end of the step.
    # (128^2: about 20 s of run, so the signal comes while it runs, whatever the machine)
    p = subprocess.Popen([sys.executable, "-m", "expansion.cli", "run", "lagrange", "--n", "128", "--scene",
                          "free-expansion", "--checkpoint-every", "2", "--quiet", "--out", "r"], cwd=tmp_path,
                         stderr=subprocess.PIPE, text=True,
                         preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))   # not ignored if we were
    deadline = time.time() + 120
    while not (tmp_path / ".r.checkpoint.npz").exists() and time.time() < deadline:
        time.sleep(0.2)
    time.sleep(1.0)
    p.send_signal(sig)
    err = p.communicate(timeout=60)[1]
    assert p.returncode == 130, err
    assert "interrupted" in err and "SystemError" not in err and "--resume continues it" in err


def test_an_interrupt_wrapped_by_a_compiled_kernels_dispatch_is_still_an_interrupt(monkeypatch, capsys):
    import expansion.cli as cli

    def wrapped(*a, **k):
        try:
            raise KeyboardInterrupt
        except KeyboardInterrupt as exc:
            raise SystemError("CPUDispatcher(<function remap>) returned a result with an exception set") from exc
    monkeypatch.setattr(cli, "_dispatch", wrapped)
    assert main(["run", "euler", "--n", "12"]) == 130
    assert "interrupted" in capsys.readouterr().err


def test_an_exception_inside_a_compiled_kernel_ends_the_process_as_an_internal_error(tmp_path):
    # a kernel that raises (numba's own exception path, not a Python one) must end the run: one message
    # that names what failed, exit 1, the process gone, nothing half-written
    script = tmp_path / "boom.py"
    script.write_text(
        "import sys, numba\n"
        "from expansion.methods.lagrange import solver\n"
        "@numba.njit(cache=False)\n"
        "def remap_check(x):\n"
        "    if x > 0.0:\n"
        "        raise ValueError('a zone went bad in the remap')\n"
        "    return x\n"
        "original = solver.LagrangeSolver.advance\n"
        "def advance(self, s, dt):\n"
        "    remap_check(dt)\n"
        "    return original(self, s, dt)\n"
        "solver.LagrangeSolver.advance = advance\n"
        "from expansion.cli import main\n"
        "sys.exit(main(['run', 'lagrange', '--n', '12', '--out', 'r']))\n")
    p = subprocess.run([sys.executable, str(script)], cwd=tmp_path, capture_output=True, text=True, timeout=300)
    err = p.stderr.strip().splitlines()
    assert p.returncode == 1 and len(err) == 1, p.stderr
    assert "internal error: ValueError: a zone went bad in the remap" in err[0]
    assert not (tmp_path / "r").exists() and sorted(x.name for x in tmp_path.iterdir()) == ["boom.py"]
