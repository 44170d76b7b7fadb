"""A study's independent runs (Table I's rows, the envelope, the bench's sweep, the reference ladder),
here on a process pool or on a Dask cluster.

A study hands over its pending rows (dicts with at least ``method``, ``n`` and ``layout``) and a
:class:`Rows`: how one row runs into its folder under a results root, where that folder is, and how
its result is read back from the folder. Here (``jobs``), rows run in worker processes that write
their folders themselves, costliest first. On a cluster (``scheduler``, a Dask scheduler's address,
or ``"local"`` for a :class:`distributed.LocalCluster` of ``jobs`` one-thread workers), each row
runs on a worker in a temporary folder of the worker's own; the worker sends the folder's files
back and this process writes them into its own results root by the safe path every run takes
(checked, locked, staged, marked, renamed in: :func:`expansion.core.folders.install`). A worker of
other code (another :func:`expansion.core.provenance.source_hash`) is refused with one line; a
worker lost mid-run has its run sent to another worker by the scheduler; Ctrl-C cancels the runs
not yet done.
"""
from __future__ import annotations

import functools
import json
import logging
import os
import shutil
import socket
import subprocess
import sys
import tempfile
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

from expansion.core import folders, provenance
from expansion.core.errors import InputError, PluginError
from expansion.core.record import Record

log = logging.getLogger(__name__)

CONNECT_S = 20          # seconds to reach a scheduler before giving up
MPI_RANKS = 2           # the ranks of a particle row too large for one (Table I's 512^2, the disorder study's)
WORKER_WAIT_S = 60      # seconds to wait for a first worker


@dataclass(frozen=True)
class Rows:
    """How a study's rows run: ``run(row, root, threads=None)`` runs one row into its folder under
    ``root`` (a module-level function or a partial of one: it is sent to worker processes) and
    returns its result; ``folder(root, row)`` is that folder; ``read(row, folder)`` is the same
    result from the finished folder (for a row a cluster ran)."""

    run: Callable
    folder: Callable
    read: Callable


def read_record(row: dict, folder: Path) -> Record:
    """A finished row's Record, from its folder (the ``read`` of a study whose rows return Records)."""
    return Record.load(folder)


def cost(row: dict) -> float:
    """A row's expected cost (arbitrary units, for ordering only): N x steps ~ n^3 times the row's
    ``weight``, its Method's ``cost`` (the price of a particle-step or zone-step: the pair work per
    atom-step is about 8 grid-cell updates', measured, docs/decisions.md; :func:`expansion.api.weight`)."""
    return float(row["n"]) ** 3 * float(row.get("weight", 1.0))


def threads_of(row: dict, jobs: int) -> int | None:
    """One thread for a particle row beside other rows; None (the method's default) otherwise."""
    return 1 if jobs > 1 and row["layout"] == "particles" and not row.get("mpi") else None


def unfinished(todo: list[dict], finished, reused) -> list[dict]:
    """The rows of ``todo`` still to run, in order: a row for which ``finished(row)`` gives a stored
    result is handed to ``reused(row, result)`` instead."""
    pending = []
    for r in todo:
        rec = finished(r)
        if rec is None:
            pending.append(r)
        else:
            reused(r, rec)
    return pending


def in_order(done: list[dict], todo: list[dict]) -> None:
    """Sort ``done`` back into ``todo``'s order (its rows are ``todo``'s own: :func:`run_rows` reports
    the rows it was given, not copies), however the rows finished."""
    order = {id(r): i for i, r in enumerate(todo)}
    done.sort(key=lambda r: order[id(r)])


def run_rows(pending: list[dict], rows: Rows, root: str | Path, report, jobs: int = 2,
             scheduler: str | None = None, failed=None, ordered: bool = False) -> list[tuple[dict, PluginError]]:
    """Run ``pending`` and call ``report(row, result)`` here as each finishes.

    Here: rows that run on several MPI ranks (``row["mpi"]``) first, one at a time (they use every
    core), then the rest costliest first, ``jobs`` at once, a particle row on one thread (two
    one-thread rows side by side finish sooner than the same two one after the other on two
    threads each: docs/decisions.md); ``ordered``: in the order given instead. With ``scheduler``,
    every row goes to the cluster.

    A row whose plugin method raised (:class:`PluginError`) fails alone: with ``failed``, it is
    handed to ``failed(row, error)`` and the others go on; the failures are returned (for the study
    to write its tables with those rows marked, then :func:`raise_failures`). Without ``failed`` the
    error ends the study."""
    failures = []

    def take(r, result_of):
        try:
            result = result_of()
        except PluginError as exc:
            if failed is None:
                raise
            failures.append((r, exc))
            log.warning(f"failed: {r.get('label', r['method'])} n = {r['n']}: {exc}")
            failed(r, exc)
            return
        report(r, result)

    if scheduler:
        _on_cluster(pending, rows, str(root), take, jobs, scheduler)
        return failures
    run = functools.partial(rows.run, root=str(root))
    for r in [r for r in pending if r.get("mpi")]:
        take(r, functools.partial(run, r))
    queue = [r for r in pending if not r.get("mpi")]
    if not ordered:
        queue.sort(key=cost, reverse=True)
    if jobs <= 1 or len(queue) <= 1:
        for r in queue:
            take(r, functools.partial(run, r))
        return failures
    with ProcessPoolExecutor(max_workers=jobs) as pool:   # its queue hands the rows out in this order
        futures = {pool.submit(run, r, threads=threads_of(r, jobs)): r for r in queue}
        for f in as_completed(futures):
            take(futures[f], f.result)
    return failures


def raise_failures(failures: list[tuple[dict, PluginError]], total: int) -> None:
    """After a study has written its tables: one PluginError for the rows that failed (the first's
    traceback kept for ``--traceback``), or nothing."""
    if not failures:
        return
    rows = "; ".join(f"{r.get('label', r['method'])} n = {r['n']}" for r, _ in failures)
    err = PluginError(f"{len(failures)} of {total} rows failed ({rows}), marked failed in the tables: "
                      f"{failures[0][1]}")
    err.trace = failures[0][1].trace
    raise err


def failed_meta(row: dict, exc: BaseException) -> dict:
    """What a study's tables show of a row whose method raised: status ``failed`` and the message."""
    return dict(status="failed", message=str(exc), method=row["method"], n=row["n"], wall_s=None, steps=None)


def run_on_ranks(row: dict, out: Path, extra: tuple = ()) -> dict:
    """``expansion run`` of ``row`` (method, n, params) on its ``mpi`` ranks into ``out``, one thread a
    rank (``extra``: more CLI arguments); its summary, read back from ``out``."""
    ranks = row["mpi"]
    mpiexec = shutil.which("mpiexec", path=os.path.dirname(sys.executable)) or shutil.which("mpiexec")
    if mpiexec is None:
        raise InputError(f"{row.get('label', row['method'])} n = {row['n']} runs on {ranks} MPI ranks, and there is no mpiexec")
    flags = [f"--{k.replace('_', '-')}={v}" for k, v in row["params"].items()]
    cmd = [mpiexec, "-np", str(ranks), sys.executable, "-m", "expansion.cli", "run", row["method"],
           "--n", str(row["n"]), "--threads", "1", "--out", str(out), "--quiet", *extra, *flags]
    done = subprocess.run(cmd, capture_output=True, text=True)
    try:
        return json.loads((out / "summary.json").read_text())
    except (OSError, ValueError):
        last = (done.stderr.strip().splitlines() or ["no output"])[-1]
        raise InputError(f"{row.get('label', row['method'])} n = {row['n']} on {ranks} ranks wrote no result "
                         f"(exit {done.returncode}: {last})") from None


# -- on a Dask cluster ---------------------------------------------------------------------------

class WorkerMismatch(InputError):
    """A worker runs other code than this process."""


def on_worker(run: Callable, folder: Callable, row: dict, threads: int | None, source: str) -> dict:
    """On a worker: refuse other code, run ``row`` into a fresh temporary root of this worker's, and
    return its folder's files (name -> bytes) and where it ran. The temporary root is this call's
    own (mkdtemp) and goes when the call ends."""
    mine = provenance.source_hash()
    if mine != source:
        raise WorkerMismatch(f"worker {socket.gethostname()} runs other expansion code (source hash {mine}, "
                             f"this client's {source}): install the same version on every worker")
    tmp = Path(tempfile.mkdtemp(prefix="expansion-worker-"))
    try:
        run(row, root=str(tmp), threads=threads)
        made = folder(tmp, row)
        entries = list(made.iterdir())
        if any(not p.is_file() for p in entries):
            raise InputError(f"{made.name}: a results folder holds only files")
        return dict(files={p.name: p.read_bytes() for p in entries if p.name != folders.MARKER},
                    host=socket.gethostname(), folder=str(made))
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def _install(rows: Rows, root: Path, row: dict, sent: dict):
    """A row a worker ran, into this process's results root; its result read back from there. The
    summary says where it ran (``worker``) and where it is now (``out``)."""
    files = dict(sent["files"])
    target = rows.folder(root, row)
    if "summary.json" in files:
        meta = json.loads(files["summary.json"])
        meta.update(out=str(target), worker=dict(host=sent["host"], folder=sent["folder"]))
        files["summary.json"] = (json.dumps(meta, indent=2) + "\n").encode()
    folders.install(files, target, dict(method=row["method"], n=row["n"], worker=sent["host"]))
    return rows.read(row, target)


def _probe(scheduler: str) -> None:
    """A tcp:// address that refuses connections fails here at once (Dask itself retries until its
    timeout)."""
    host, _, port = scheduler.removeprefix("tcp://").rpartition(":")
    if not scheduler.startswith("tcp://") or not port.isdigit() or not host:
        if "://" not in scheduler:
            raise InputError(f"--scheduler {scheduler}: give a Dask scheduler's address, tcp://HOST:PORT (or local)")
        return
    try:
        socket.create_connection((host.strip("[]"), int(port)), timeout=CONNECT_S).close()
    except OSError as exc:
        raise InputError(f"cannot reach the Dask scheduler at {scheduler}: {exc.strerror or exc}") from None


def connect(scheduler: str, jobs: int):
    """A Dask client of ``scheduler`` (an address, or ``local``: a LocalCluster of ``jobs``
    one-thread worker processes) whose workers all run this code; InputError otherwise."""
    import distributed   # deferred: dask's import costs a second and only --scheduler needs it
    if scheduler != "local":
        _probe(scheduler)
    try:
        if scheduler == "local":
            cluster = distributed.LocalCluster(n_workers=max(1, jobs), threads_per_worker=1, processes=True,
                                               dashboard_address=None)
            client = distributed.Client(cluster)
        else:
            client = distributed.Client(scheduler, timeout=CONNECT_S)
    except (OSError, TimeoutError, ValueError) as exc:
        raise InputError(f"cannot reach the Dask scheduler at {scheduler}: {str(exc).splitlines()[0]}") from None
    try:
        client.wait_for_workers(1, timeout=WORKER_WAIT_S)
    except (TimeoutError, OSError):
        client.close()
        raise InputError(f"the Dask scheduler at {scheduler} has no workers (waited {WORKER_WAIT_S} s): "
                         "start some with `dask worker ADDRESS --nthreads 1`") from None
    mine = provenance.source_hash()
    other = {addr: h for addr, h in client.run(provenance.source_hash).items() if h != mine}
    if other:
        client.close()
        addr, h = next(iter(other.items()))
        raise WorkerMismatch(f"{len(other)} worker(s) of {scheduler} run other expansion code ({addr}: source "
                             f"hash {h}, this client's {mine}): install the same version on every worker")
    return client


def _on_cluster(pending, rows: Rows, root: str, take, jobs: int, scheduler: str) -> None:
    """Every row on the cluster; ``take(row, result_of)`` here as each finishes."""
    import distributed   # deferred, as in connect()
    if not pending:
        return
    client = connect(scheduler, jobs)
    source = provenance.source_hash()
    futures = {}
    try:
        workers = len(client.scheduler_info().get("workers", {}))
        log.info(f"cluster {scheduler}: {workers} worker(s), {len(pending)} run(s)")
        for r in sorted(pending, key=cost, reverse=True):
            f = client.submit(on_worker, rows.run, rows.folder, r, threads_of(r, jobs=2), source,   # rows side by side
                              pure=False, priority=int(cost(r) // 1000))
            futures[f] = r
        for f in distributed.as_completed(list(futures)):
            def result(f=f):
                try:
                    sent = f.result()
                except distributed.KilledWorker as exc:
                    raise InputError(f"{futures[f]['method']} n = {futures[f]['n']} killed every worker it was "
                                     f"sent to ({exc}); the cluster gave up on it") from None
                return _install(rows, Path(root), futures[f], sent)
            take(futures[f], result)
    except BaseException:
        client.cancel(list(futures), force=True)
        raise
    finally:
        cluster = client.cluster
        client.close()
        if cluster is not None and scheduler == "local":
            cluster.close()
