"""The timing suite (benchmarks/, asv) measures what it says: its baselines do the project's arithmetic,
its sides do what they are named for, asv discovers and runs it, and its page is computed from asv's
results. Nothing here times anything against a limit."""
import importlib.util
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from expansion.core import kernels
from expansion.core.problem import Problem

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "benchmarks"))

from benchmarks import baselines, per_step, throughput, trajectory   # noqa: E402  (the suite's own package)

_spec = importlib.util.spec_from_file_location("suite_report", REPO / "benchmarks" / "report.py")
suite_report = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(suite_report)


def _direct_forces(x, L, h):
    d = x[:, None, :] - x[None, :, :]
    d -= L * np.rint(d / L)
    r = np.sqrt(np.sum(d * d, axis=-1))
    np.fill_diagonal(r, 1.0)
    g = -kernels.lucy_dwdr(r, h) / r
    np.fill_diagonal(g, 0.0)
    return np.sum(g[..., None] * d, axis=1), int(np.count_nonzero(np.triu(r < h, 1)))


@pytest.mark.parametrize("n", [12, 20])
def test_lucy_cell_list_forces_equal_the_direct_sum(n):
    problem = Problem(n, jitter=0.3, seed=2)
    x, L = problem.lattice()
    ref, pairs = _direct_forces(x, L, problem.h)
    f = np.zeros_like(x)
    assert baselines.lucy_forces(x, L, problem.h, f) == pairs
    assert np.max(np.abs(f - ref)) < 1e-12 * np.max(np.abs(ref))
    g = np.zeros_like(x)
    baselines.lucy_forces_parallel(x, L, problem.h, g)
    assert np.max(np.abs(g - ref)) < 1e-12 * np.max(np.abs(ref))


def test_lucy_baseline_refuses_a_box_its_half_stencil_cannot_cover():
    x, L = Problem(8).lattice()          # L = 15.2 < 3 h
    with pytest.raises(ValueError, match="3 h"):
        baselines.lucy_md(x, np.zeros_like(x), L, 6.0, 0.05, 1)


def test_lucy_md_conserves_energy_and_momentum():
    problem = Problem(16)
    x0, L = problem.lattice()
    x, v = baselines.lucy_md(x0, np.zeros_like(x0), L, problem.h, 0.05, 200)
    def energy(x, v):
        d = x[:, None, :] - x[None, :, :]
        d -= L * np.rint(d / L)
        r = np.sqrt(np.sum(d * d, axis=-1))
        return 0.5 * np.sum(v * v) + 0.5 * (np.sum(kernels.lucy_w(r, problem.h)) - len(x) * kernels.lucy_w(0.0, problem.h))
    E0, E1 = energy(x0, np.zeros_like(x0)), energy(x, v)
    assert 0.5 * np.sum(v * v) > 1e-3 * abs(E0)        # the lattice has started to move
    assert abs(E1 - E0) < 1e-5 * abs(E0)
    assert np.max(np.abs(v.sum(axis=0))) < 1e-10


@pytest.mark.lammps
def test_the_step_parts_sides_do_what_they_are_named_for_the_same_steps():
    """Every side ran the same steps; the hook was called at every sample step except on LAMMPS alone's
    side, only the sampling sides sampled, and only the scene's side evaluated K, every k_every-th sample."""
    rounds = 1
    r = per_step.paired_rounds(16, rounds=rounds, cadences=2)
    every, total = r["every"], (rounds + 1) * r["steps"]
    calls = total // every
    c = r["counts"]
    assert r["steps"] == 2 * every * r["k_every"]
    assert c["lammps"]["calls"] == 0 and r["ratios"]["lammps"] == [1.0]
    assert c["hook"]["calls"] == calls and c["hook"]["samples"] == 0
    assert c["energy"]["samples"] == calls and c["energy"]["k"] == 0
    assert c["samples"]["samples"] == calls and c["samples"]["k"] == 0
    assert c["scene"]["samples"] == calls and c["scene"]["k"] == calls // r["k_every"] > 0
    assert all(len(v) == rounds and v[0] > 0 for v in r["ratios"].values())


@pytest.mark.parametrize("kernel", ["euler_rhs", "lagrange_forces"])
def test_a_kernels_two_forms_in_the_suite_give_the_same_numbers(kernel):
    """The suite times the compiled call against its NumPy form: the same arithmetic on the same state."""
    out = {}
    for form in ("compiled", "numpy"):
        k = throughput.Kernels()
        k.setup(16, kernel, form)
        out[form] = k.call()
    a, b = (v[0] if isinstance(v, tuple) else v for v in (out["compiled"], out["numpy"]))   # forces (and aux)
    assert np.max(np.abs(a - b)) <= 1e-12 * np.max(np.abs(b))


def test_the_deposit_has_no_numpy_form_and_asv_is_told_so():
    with pytest.raises(NotImplementedError):
        throughput.Kernels().setup(16, "k_deposit", "numpy")


def test_the_h5md_benchmark_writes_every_frame_into_its_own_temporary_folder():
    b = trajectory.H5mdWrite()
    b.setup(64, True)
    folder = Path(b.tmp.name)
    b.time_write(64, True)
    b.time_write(64, True)
    assert list(folder.iterdir()) == []        # each file removed by the benchmark that wrote it
    b.teardown(64, True)
    assert not folder.exists()


def test_the_loop_time_is_read_from_a_lammps_log_or_refused():
    log = "Loop time of 1.5 on 2 procs for 400 steps with 4096 atoms\n"
    assert throughput._loop_time("Loop time of 9 on 1 procs\n" + log) == 1.5
    with pytest.raises(ValueError, match="Loop time"):
        throughput._loop_time("nothing here")


def _asv(tmp_path, *args):
    """asv with its machine file, config and results in tmp_path (HOME too: asv keeps its machine file there)."""
    env = dict(os.environ, HOME=str(tmp_path))
    return subprocess.run([str(Path(sys.executable).parent / "asv"), *args, "--config", str(tmp_path / "asv.conf.json")],
                          cwd=tmp_path, env=env, capture_output=True, text=True, timeout=900)


@pytest.mark.subprocess
def test_asv_discovers_the_suite_runs_a_part_and_the_page_is_computed_from_its_results(tmp_path):
    conf = json.loads((REPO / "benchmarks" / "asv.conf.json").read_text())
    conf.update(repo=str(REPO), benchmark_dir=str(REPO / "benchmarks" / "benchmarks"),
                results_dir=str(tmp_path / "results"), html_dir=str(tmp_path / "html"))
    (tmp_path / "asv.conf.json").write_text(json.dumps(conf))
    r = _asv(tmp_path, "machine", "--yes", "--machine", "ci")
    assert r.returncode == 0, r.stderr
    commit = subprocess.run(["git", "rev-parse", "HEAD"], cwd=REPO, capture_output=True, text=True).stdout.strip()
    r = _asv(tmp_path, "run", "--python=same", "--quick", "--machine", "ci", "--set-commit-hash", commit,
             "-b", r"Kernels\.time_call")
    assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-2000:]
    info = json.loads((tmp_path / "results" / "benchmarks.json").read_text())
    assert {"per_step.StepParts.track_rate_over_lammps", "throughput.ParticleStep.time_steps",
            "throughput.LmpLoop.track_loop_s",
            "trajectory.H5mdWrite.time_write", "cluster.Table1Quick.time_table1_quick"} <= set(info)
    page = tmp_path / "performance.md"
    assert suite_report.main(["--results", str(tmp_path / "results"), "--out", str(page), "--machine", "ci"]) == 0
    text = page.read_text()
    assert f"commit {commit[:7]}" in text and "## Kernels" in text
    data, _, _ = suite_report.load(tmp_path / "results", "ci")
    ker = suite_report.values(data, info, "throughput.Kernels.time_call")
    for n in (96, 192):
        for kernel in ("euler_rhs", "lagrange_forces"):
            c, p = (suite_report.get(ker, n, kernel, f)["result"] for f in ("compiled", "numpy"))
            assert c > 0 and p > 0
            assert f"| {kernel} | {n} | " in text and f" | {suite_report.fmt(p / c)} |" in text   # the ratio beside them
        assert f"| k_deposit | {n} | " in text    # compiled only: its NumPy cell is a dash
    assert "## SPAM's step" not in text       # not run: no table, not an empty one


def test_the_report_says_in_one_line_when_there_are_no_results(tmp_path):
    with pytest.raises(SystemExit, match="no asv results"):
        suite_report.main(["--results", str(tmp_path / "none"), "--out", str(tmp_path / "p.md")])
    assert not (tmp_path / "p.md").exists()
