"""Sweeps on a Dask cluster: a real scheduler and two workers on 127.0.0.1, every process ended by
its PID; the rows against the local run digit for digit; a worker killed mid-sweep; a worker of other
code refused; Ctrl-C on the client."""
import csv
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from expansion.core import folders, pool, provenance
from expansion.core.errors import InputError
from expansion.studies import table1

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
from benchmarks.cluster import localhost_cluster   # noqa: E402  (the timing suite's, shared with it)

BIN = Path(sys.executable).parent
pytestmark = pytest.mark.subprocess


def table_rows(root: Path) -> list[dict]:
    """table1.csv's rows without their wall times."""
    with open(Path(root) / "table1.csv") as f:
        return [{k: v for k, v in r.items() if k != "wall_s"} for r in csv.DictReader(f)]


def _cli(*args, cwd):
    return subprocess.run([str(BIN / "expansion"), *args], capture_output=True, text=True, cwd=cwd, timeout=600)


@pytest.fixture
def cluster(tmp_path):
    """A scheduler and two one-thread workers (no nanny: a killed worker stays dead) on 127.0.0.1;
    (address, [Popen]); all of them ended by PID afterwards."""
    with localhost_cluster(tmp_path) as (address, procs):
        assert address.startswith("tcp://127.0.0.1:")
        yield address, procs


def test_table1_on_two_workers_is_the_local_table_digit_for_digit_and_survives_a_killed_worker(cluster, tmp_path):
    import distributed
    address, procs = cluster
    local = _cli("table1", "--quick", "--root", str(tmp_path / "local"), cwd=tmp_path)
    assert local.returncode == 0, local.stderr
    remote = _cli("table1", "--quick", "--scheduler", address, "--root", str(tmp_path / "remote"), cwd=tmp_path)
    assert remote.returncode == 0, remote.stderr
    assert "2 worker(s)" in remote.stdout
    assert table_rows(tmp_path / "remote") == table_rows(tmp_path / "local")     # every digit but the wall times
    one = json.loads((tmp_path / "remote" / "table1" / "spam-n64" / "summary.json").read_text())
    assert one["out"] == str(tmp_path / "remote" / "table1" / "spam-n64") and one["worker"]["folder"] != one["out"]
    assert folders.read_marker(tmp_path / "remote" / "table1" / "spam-n64")["files"] == \
        folders.read_marker(tmp_path / "local" / "table1" / "spam-n64")["files"]
    again = _cli("table1", "--quick", "--scheduler", address, "--root", str(tmp_path / "remote"), cwd=tmp_path)
    assert again.returncode == 0 and again.stdout.count("reused") == len(table_rows(tmp_path / "local"))

    # the sweep again from nothing; one worker is killed (SIGKILL, by its PID) while it runs a row
    sweep = subprocess.Popen([str(BIN / "expansion"), "table1", "--quick", "--scheduler", address,
                              "--root", str(tmp_path / "killed")], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                             text=True, cwd=tmp_path)
    with distributed.Client(address, timeout=20) as client:
        pids = client.run(os.getpid)                     # worker address -> its PID
        victim = None
        deadline = time.monotonic() + 120
        while victim is None and time.monotonic() < deadline and sweep.poll() is None:
            busy = [w for w, keys in client.processing().items() if keys]
            victim = busy[0] if busy else None
            time.sleep(0.05)
        assert victim is not None, "no worker was ever busy"
        os.kill(pids[victim], signal.SIGKILL)
        killed = next(p for p in procs if p.pid == pids[victim])
        killed.wait(timeout=20)
    stdout, stderr = sweep.communicate(timeout=600)
    assert sweep.returncode == 0, stderr
    assert table_rows(tmp_path / "killed") == table_rows(tmp_path / "local")     # every row, the same numbers
    stray = [p for p in (tmp_path / "killed").rglob("*") if ".stage-" in p.name or p.name.endswith(".tmp")]
    assert stray == []


def test_ctrl_c_on_the_client_cancels_the_sweep_and_exits_130_leaving_only_whole_results(cluster, tmp_path):
    address, _ = cluster
    root = tmp_path / "cut"
    # SIGINT at its default in the client: a test suite started in the background (`make test &`)
    # passes SIGINT on ignored, and Python keeps an ignored SIGINT ignored
    sweep = subprocess.Popen([str(BIN / "expansion"), "table1", "--quick", "--scheduler", address, "--root", str(root)],
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=tmp_path,
                             preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    line = sweep.stdout.readline()                       # "cluster ...: 2 worker(s), 16 run(s)"
    assert "worker(s)" in line, sweep.stderr.read() if sweep.poll() is not None else line
    sweep.stdout.readline()                              # the first row is in
    sweep.send_signal(signal.SIGINT)
    _, stderr = sweep.communicate(timeout=120)
    assert sweep.returncode == 130, stderr
    assert "interrupted" in stderr and "Traceback" not in stderr
    assert not (root / "table1.csv").exists()
    done = [p for p in (root / "table1").iterdir() if not p.name.startswith(".")]
    # the reported row is in; others may be too (they can all finish while the client takes the
    # signal, and still no table is written): every one whole
    assert 1 <= len(done) <= len(table1.rows(quick=True))
    for p in done:                                       # each one complete and marked
        assert folders.read_marker(p) is not None and (p / "summary.json").exists()
    assert [p.name for p in (root / "table1").iterdir() if ".stage-" in p.name] == []


def test_a_worker_of_other_code_is_refused_in_one_line(tmp_path):
    with pytest.raises(pool.WorkerMismatch, match="other expansion code .*install the same version"):
        pool.on_worker(table1._run_row, table1.folder, table1.rows(quick=True)[0], None, "0" * 16)
    assert issubclass(pool.WorkerMismatch, InputError)          # the CLI's one line, exit 2


def test_an_unreachable_scheduler_is_one_line_before_any_work(tmp_path):
    done = _cli("table1", "--quick", "--scheduler", "tcp://127.0.0.1:9", "--root", str(tmp_path / "r"), cwd=tmp_path)
    assert done.returncode == 2 and "Traceback" not in done.stderr
    assert done.stderr.strip().startswith("expansion: error: cannot reach the Dask scheduler at tcp://127.0.0.1:9")
    assert not (tmp_path / "r").exists()
    bad = _cli("table1", "--quick", "--scheduler", "127.0.0.1:9", "--root", str(tmp_path / "r"), cwd=tmp_path)
    assert bad.returncode == 2 and "tcp://HOST:PORT" in bad.stderr


def test_install_writes_a_sent_folder_by_the_safe_path_and_refuses_a_foreign_one(tmp_path):
    out = tmp_path / "a" / "run"
    folders.install({"summary.json": b"{}\n", "history.csv": b"t\n0\n"}, out, dict(method="x"))
    assert sorted(p.name for p in out.iterdir()) == [folders.MARKER, "history.csv", "summary.json"]
    assert folders.read_marker(out)["method"] == "x"
    folders.install({"summary.json": b"{}\n"}, out)                       # ours: replaced
    assert sorted(p.name for p in out.iterdir()) == [folders.MARKER, "summary.json"]
    (out / "mine.txt").write_text("a user's file")
    with pytest.raises(InputError, match="refusing to replace"):
        folders.install({"summary.json": b"{}\n"}, out)
    assert (out / "mine.txt").read_text() == "a user's file"
    with pytest.raises(InputError, match="refusing a sent file"):
        folders.install({"../x": b""}, tmp_path / "b" / "run")
    assert not (tmp_path / "b").exists() and not (tmp_path / "x").exists()
    assert len(provenance.source_hash()) == 16


def test_mpi_ranks_puts_every_particle_row_on_k_ranks_and_refuses_nonsense():
    rows = table1.rows(quick=True, mpi_ranks=2)
    assert {r["mpi"] for r in rows if r["layout"] == "particles"} == {2}
    assert {r["mpi"] for r in rows if r["layout"] == "grid"} == {0}
    assert {r["mpi"] for r in table1.rows(quick=True, mpi_ranks=1)} == {0}      # one rank: in this process
    assert {r["mpi"] for r in table1.rows(extended=True) if r["n"] == 512} == {table1.MPI_RANKS}
    for bad in (0, -1, True, 1.5):
        with pytest.raises(InputError, match="--mpi-ranks"):
            table1.rows(quick=True, mpi_ranks=bad)


def test_table1_rows_on_two_mpi_ranks_give_the_one_rank_numbers(tmp_path):
    one = _cli("table1", "--quick", "--methods", "spam", "--root", str(tmp_path / "one"), cwd=tmp_path)
    two = _cli("table1", "--quick", "--methods", "spam", "--mpi-ranks", "2", "--root", str(tmp_path / "two"), cwd=tmp_path)
    assert one.returncode == 0 and two.returncode == 0, one.stderr + two.stderr
    a, b = table_rows(tmp_path / "one"), table_rows(tmp_path / "two")
    assert [r["size"] for r in a] == [r["size"] for r in b] == ["32^2", "64^2"]
    for ra, rb in zip(a, b):      # LAMMPS's own MPI: the same run to round-off (sums in another order;
        for key in ("t_max", "K_max", "t_min", "K_min"):     # measured: 3e-14 at most)
            assert float(rb[key]) == pytest.approx(float(ra[key]), rel=1e-12), key
    summary = json.loads((tmp_path / "two" / "table1" / "spam-n32" / "summary.json").read_text())
    assert summary["command"].count("--threads 1") == 1 and "run spam" in summary["command"]
