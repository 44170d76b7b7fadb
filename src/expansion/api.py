"""The Python entry point: ``expansion.run(method, n, scene=...) -> Record``.

This is the one code path behind the CLI and every study, and it runs one way: :func:`plan`
validates everything before any work or any folder (the method and its parameters, n, the scene
and what it asks of the method, the memory the run needs, the threads, the results folder);
:func:`execute` takes the results folder's lock and has the method run in a hidden staging folder
(the one loop, :mod:`expansion.methods.controller`, drives it); :mod:`expansion.writer` adds the
extrema, the paper's row and the provenance and writes the folder's files, pictures and marker;
the finished folder is then moved into ``out`` by renames (the old one, if it is a results folder
this program wrote, is set aside first and removed last). An interrupted or failed run leaves
nothing but its checkpoint.
"""
from __future__ import annotations

import dataclasses
import math
import json
import logging
import os
import shutil
import tempfile
import time
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from expansion import writer
from expansion.core import folders, provenance, runtime
from expansion.core import params as options
from expansion.core import checkpoint as checkpoint_mod
from expansion.core.checkpoint import Checkpoint
from expansion.core.errors import ExpansionWarning, InputError
from expansion.core.problem import Problem
from expansion.core.record import Record, to_json
from expansion.core.scene import Scene
from expansion.methods.method import Method
from expansion.methods.registry import all_methods, get, plugin_errors  # noqa: F401 (plugin_errors re-exported)
from expansion.methods.lammps.runner import LammpsUnavailable, mpi_finalize, mpi_rank  # noqa: F401 (re-exported)

log = logging.getLogger(__name__)


def dump_file(scene: Scene) -> str | None:
    """The trajectory file a run of ``scene`` writes into its folder, or None."""
    if scene.dump_every is None:
        return None
    return folders.H5MD if scene.dump_format == "h5md" else folders.DUMP


def checkpoint_file(out: str | os.PathLike) -> Path:
    """The checkpoint of the run whose results folder is ``out``: ``.<name>.checkpoint.npz`` beside it."""
    return checkpoint_mod.beside(out)


def default_out(method: str, n: int, scene: Scene, root: str | os.PathLike = "results", problem: dict | None = None,
                **params) -> Path:
    """``results/<scene>/<tag>-n<N>``: the one name of a run's folder (:meth:`Method.tag`), with any
    change of the Problem (``-jitter_0.1``) after it, and ``-dumpDT`` (``-h5mdDT``) for a run that
    writes a LAMMPS dump (an H5MD trajectory) every DT (so that a plain run never replaces a folder
    holding a trajectory, or its analysis)."""
    extra = "".join(f"-{k}_{v:g}" if isinstance(v, float) else f"-{k}_{v}" for k, v in sorted((problem or {}).items()))
    if scene.dump_every is not None:
        extra += f"-{'h5md' if scene.dump_format == 'h5md' else 'dump'}{scene.dump_every:g}"
    return Path(root) / scene.name / f"{get(method).tag(make_params(method, **params))}-n{n}{extra}"


def make_params(method: str, **params):
    """The method's frozen Params; unknown keys, wrong types and bad values are InputErrors."""
    m = get(method)
    names = {f.name for f in dataclasses.fields(m.Params)}
    unknown = sorted(set(params) - names)
    if unknown:
        raise InputError(f"method {method!r} has no parameter {', '.join(unknown)}; "
                         f"it takes {', '.join(sorted(names))}")
    return m.Params(**options.coerce(m.Params, params))


@dataclass(frozen=True)
class Plan:
    """A validated run: everything :func:`run` needs, nothing done yet."""

    method: Method
    params: object
    problem: Problem
    scene: Scene
    out: Path | None          # absolute; None: nothing is saved
    shown: str | None         # ``out`` as the user wrote it, for messages
    resume: bool
    writer: bool              # this process writes (rank 0 under mpirun)
    checkpoint_key: dict      # what a checkpoint must match to be continued (method, n, parameters, scene)
    checkpoint_path: Path | None   # beside ``out``; None: an unsaved run's, in its working folder

    def checkpoint_in(self, workdir: Path) -> Path:
        """Where this run's checkpoint is, given the working folder of an unsaved run."""
        return self.checkpoint_path if self.checkpoint_path is not None else workdir / checkpoint_mod.UNSAVED


def plan(method: str, n: int, scene: Scene | None = None, out: str | os.PathLike | None = None,
         save: bool = True, resume: bool = False, problem: dict | None = None, **params) -> Plan:
    """Validate a run completely, touching nothing (see the module docstring); InputError if it is bad."""
    m = get(method)
    p = make_params(method, **params)
    scene = scene or Scene.table1()
    if not isinstance(scene, Scene):
        raise InputError(f"scene must be a Scene, got {scene!r}")
    if isinstance(n, bool) or not isinstance(n, int):
        raise InputError(f"n must be an integer, got {n!r}")
    prob = Problem(n, name=scene.problem, **(problem or {}))
    _check_scene(m, scene)
    if m.validate is not None:
        m.validate(prob, scene, p)
    _check_resources(m, prob, p)
    writer = mpi_rank() == 0
    if scene.dump_every is not None and scene.dump_format == "lammps" and (resume or scene.checkpoint_every):
        raise InputError("a LAMMPS text dump cannot be resumed (its gzip stream cannot be cut back to a checkpoint's "
                         "frame): use --dump-format h5md, which resumes, or run without --checkpoint-every")
    if resume and not save:
        raise InputError("--resume continues a saved run; there is nothing to resume without a results folder")
    target = shown = None
    if save:
        shown = str(out) if out is not None else str(default_out(method, n, scene, problem=problem, **params))
        target = Path(shown).absolute()
        if writer:
            folders.check_out(target, shown, dump=dump_file(scene))
    ck_path = checkpoint_mod.beside(target) if target is not None else None
    if resume and not ck_path.exists():
        raise InputError(f"--resume: no checkpoint at {ck_path} (the run had no "
                         "--checkpoint-every, or it finished); run without --resume to start from t = 0")
    # the code too: a state written by other code may not even have the same arrays (a checkpoint of an
    # older Lagrange lacked one of the ALE's tallies and failed inside the solver on --resume)
    key = dict(method=m.name, n=prob.n, params=_params_key(p), scene=_scene_key(scene),
               code=provenance.code_hash(), plugin=m.source_hash)
    # the commit is read now, with the hash (both kept for the process), not when the result is written:
    # a run during which a commit was made had been stamped with that later commit
    provenance.git()
    return Plan(m, p, prob, scene, target, shown, resume, writer, key, ck_path)


def _check_scene(m: Method, scene: Scene) -> None:
    """What the scene asks of the method must be something the method can do."""
    if scene.dump_every is not None and not m.dumps:
        raise InputError(f"--dump-every writes LAMMPS dumps; {m.name} is a grid method")
    if "mesh" in scene.images and "mesh" not in m.images:
        raise InputError(f"a mesh picture needs a Lagrangian mesh; {m.name} has none")


def _check_resources(m: Method, prob: Problem, p) -> None:
    """Refuse a run this machine cannot hold, or more threads than it has cores."""
    threads = getattr(p, "threads", None)
    cores = provenance.cores()
    if threads is not None and threads > cores:
        raise InputError(f"threads = {threads} exceeds the {cores} cores this process may use")
    need = m.memory_bytes(prob, p) if m.memory_bytes is not None else None
    have = provenance.available_memory()
    if need is not None and have is not None and need > have:
        raise InputError(f"n = {prob.n} needs about {_bytes(need)} of memory; this machine has {_bytes(have)} "
                         "available")


def _bytes(b: float) -> str:
    for unit in ("B", "KiB", "MiB", "GiB", "TiB", "PiB", "EiB"):
        if b < 1024 or unit == "EiB":
            return f"{b:.3g} {unit}"
        b /= 1024.0
    return f"{b:.3g} EiB"


def run(method: str, n: int, scene: Scene | None = None, out: str | os.PathLike | None = None,
        save: bool = True, progress=None, resume: bool = False, problem: dict | None = None,
        **params) -> Record:
    """Run ``method`` on the ``scene``'s problem at size ``n``; return the Record.

    Parameters
    ----------
    method : a name in :func:`methods` (a built-in method or a plugin's).
    n : particles (or zones) per side, >= 4.
    scene : what to record and when to stop (default :meth:`Scene.table1`).
    out : results folder (default ``results/<scene>/<tag>-n<n>``, see :func:`default_out`).
    save : write ``summary.json``, ``history.csv`` (and what the scene asks for) to ``out``.
    progress : optional callable ``(t, t_expected_stop)`` called after each sample.
    resume : continue from the checkpoint beside ``out`` (``scene.checkpoint_every`` writes them).
    problem : overrides of the Problem (``amplitude``, ``jitter``, ``seed``), for stress tests.
    **params : the method's settings (see its ``Params``).
    """
    return execute(plan(method, n, scene, out, save, resume, problem, **params), progress)


def execute(pl: Plan, progress=None) -> Record:
    """Run a validated :class:`Plan` (see :func:`run`)."""
    runtime.configure()   # the process settings of the kernels and LAMMPS, before the first of them
    log.debug(f"run: {pl.method.display(pl.params)} n = {pl.problem.n}, scene {pl.scene.name}, into "
              f"{pl.shown or '(not saved)'}" + (f", checkpoint {pl.checkpoint_path}" if pl.scene.checkpoint_every else ""))
    if pl.out is None or not pl.writer:   # nothing saved here (or another MPI rank saves it)
        with tempfile.TemporaryDirectory(prefix="expansion-") as tmp:
            return _run_method(pl, Path(tmp), progress if pl.writer else None, _checkpoint(pl, Path(tmp)))
    created = folders.make_parents(pl.out)
    try:
        with folders.OutputLock(pl.out):
            folders.check_out(pl.out, pl.shown, dump=dump_file(pl.scene))   # again, under the lock
            replaced = folders.read_marker(pl.out) if pl.out.is_dir() else None
            stage = folders.make_stage(pl.out)
            checkpoint = _checkpoint(pl, stage)
            try:
                record = _interruptible(pl, stage, progress, checkpoint)
                writer.store(record, pl, stage)
                left = folders.replace_folder(stage / "record", pl.out)
                if replaced is not None:   # said, never silent: the CLI prints it
                    record.meta["replaced"] = f"{pl.shown} (the results written {replaced.get('written', '?')})"
                for path in left:
                    warnings.warn(f"files added to {pl.shown} during the run were kept in {path}", ExpansionWarning)
                if checkpoint is not None and record.meta["status"] == "ok":
                    checkpoint.clear()
            finally:
                shutil.rmtree(stage, ignore_errors=True)
    except BaseException:
        folders.remove_if_empty(created)
        raise
    return record


def _checkpoint(pl: Plan, workdir: Path) -> Checkpoint | None:
    if pl.scene.checkpoint_every is None and not pl.resume:
        return None
    ck = Checkpoint(pl.checkpoint_in(workdir), pl.checkpoint_key, writer=pl.writer)
    if not pl.resume:
        ck.clear()
    return ck


class Interrupted(KeyboardInterrupt):
    """Ctrl-C or SIGTERM during a run, with where its checkpoint is and the time it reached (or why
    there is none), for the one line the CLI prints."""


def _interruptible(pl: Plan, stage: Path, progress, checkpoint) -> Record:
    try:
        return _run_method(pl, stage, progress, checkpoint)
    except KeyboardInterrupt:
        raise Interrupted(_checkpoint_note(pl, checkpoint)) from None


def _checkpoint_note(pl: Plan, checkpoint) -> str:
    if checkpoint is None:
        return "no checkpoint (run with --checkpoint-every T to be able to resume)"
    try:
        loop = checkpoint.peek()
    except (OSError, ValueError) as exc:
        return f"the checkpoint {checkpoint.path} cannot be read ({type(exc).__name__}: {exc})"
    if loop is None:
        return f"no checkpoint yet (the first was due at t = {pl.scene.checkpoint_every:g})"
    t = loop.get("t", loop.get("step", 0) * getattr(pl.params, "dt", math.nan))
    return f"checkpoint {checkpoint.path} at t = {float(t):.6g}: the same command with --resume continues it"


def _run_method(pl: Plan, workdir: Path, progress, checkpoint) -> Record:
    load = os.getloadavg()[0]
    start = time.perf_counter()
    kw = dict(checkpoint=checkpoint) if checkpoint is not None else {}
    record = pl.method.run(pl.problem, pl.scene, pl.params, workdir, progress=progress, **kw)
    writer.summarize(record, pl, time.perf_counter() - start, load)
    return record


# -- reuse of finished runs --------------------------------------------------------------------

def _params_key(p) -> dict:
    return json.loads(to_json(dataclasses.asdict(p)))


def _scene_key(scene: Scene) -> dict:
    return json.loads(to_json({k: v for k, v in dataclasses.asdict(scene).items() if k != "checkpoint_every"}))


def finished(folder: str | os.PathLike, method: str, scene: Scene, stale: bool = False, problem: dict | None = None,
             statuses: tuple = ("ok",), **params) -> Record | None:
    """The Record in ``folder`` if it is a finished run (status ok) of ``method`` with these parameters,
    this scene, this problem (``problem``: its overrides) and the same code
    (:func:`expansion.core.provenance.code_hash`); ``stale`` accepts results of other code too.
    Settings that only decide how a run executes (``run_only``: threads, compiled kernels) do not
    count: a Table I particle row run on one thread is the row of a run on two.
    ``checkpoint_every`` does not count: writing checkpoints does not change a run (a test shows it).
    ``statuses``: the outcomes that count as finished (Table I also takes a run that went unstable
    with this same code: the runs are deterministic, so running it again only repeats it)."""
    folder = Path(folder)
    try:
        meta = json.loads((folder / "summary.json").read_text())
    except (OSError, ValueError):
        return None
    # a run that wrote more than the scene asks (a dump, pictures) holds everything it needs: it counts
    extras = {"checkpoint_every"} | ({"dump_every", "dump_format"} if scene.dump_every is None else set()) \
        | ({"images"} if not scene.images else set())
    stored = {k: v for k, v in (meta.get("scene_settings") or {}).items() if k not in extras}
    same_code = (meta.get("code") or {}).get("hash") == provenance.code_hash()
    want_problem = dataclasses.asdict(Problem(meta.get("n", 4), name=scene.problem, **(problem or {})))
    want = make_params(method, **params)
    m = get(method)
    if meta.get("origin", "built-in") != m.origin or meta.get("origin_hash") != m.source_hash:
        log.debug(f"not reused: {folder} (another plugin, or its code edited since)")
        return None   # another plugin, another version of it, or its code edited since (an editable install)
    run_only = {f.name for f in dataclasses.fields(want) if f.metadata.get("run_only")}
    physics = lambda d: {k: v for k, v in (d or {}).items() if k not in run_only}   # noqa: E731
    unstable_again = meta.get("status") == "unstable" and not same_code   # other code may not fail: run it
    why = ("its status is " + str(meta.get("status")) if meta.get("status") not in statuses else
           "it went unstable with other code" if unstable_again else
           "other settings" if physics(meta.get("params")) != physics(_params_key(want)) else
           "another scene" if stored != {k: v for k, v in _scene_key(scene).items() if k not in extras} else
           "another problem" if meta.get("problem_settings") != want_problem else
           "other code (--reuse-stale takes it)" if not (same_code or stale) else None)
    if why is not None:
        log.debug(f"not reused: {folder} ({why})")
        return None
    log.debug(f"reused: {folder}" + ("" if same_code else " (other code: stale accepted)"))
    return Record.load(folder)


def checkpointed(folder: str | os.PathLike, method: str, n: int, scene: Scene, problem: dict | None = None,
                 **params) -> Record | None:
    """The history so far of an unfinished run whose results folder is ``folder``: the time series its
    checkpoint holds (every kept sample up to the checkpoint's time) as a Record whose meta has the
    method, n, L, M, params, ``status`` 'partial', the checkpoint's ``t_end`` and ``steps``; None if
    there is no checkpoint. Reads only (the run may still be going: its checkpoints are replaced by
    a rename). InputError if the checkpoint is of other settings. Each step depends on the past
    alone and a resumed run repeats the uninterrupted one step for step (tests), so these samples
    are the ones the finished run will hold."""
    pl = plan(method, n, scene, save=False, problem=problem, **params)
    ck = Checkpoint(checkpoint_mod.beside(folder), pl.checkpoint_key, writer=False)
    got = ck.load()
    if got is None:
        return None
    _, loop, cols, _ = got
    m, prob = pl.method, pl.problem
    meta = dict(method=m.name, n=prob.n, N=prob.count(m.layout), L=prob.box(m.layout), M=prob.mass(m.layout),
                params=dataclasses.asdict(pl.params), scene=scene.name, status="partial",
                t_end=float(loop["t"]), steps=int(loop["steps"]), checkpoint=str(ck.path))
    return Record({k: np.asarray(v, dtype=float) for k, v in cols.items()}, meta)


def methods() -> dict[str, Method]:
    """Every method by name: the built-in ones and the plugins that loaded."""
    return all_methods()


def weight(method: str) -> float:
    """The relative price of one of ``method``'s particle-steps or zone-steps (:attr:`Method.cost`),
    for ordering a study's rows costliest first."""
    return get(method).cost


def layout(method: str) -> str:
    """"particles" or "grid": which discretisation ``method`` uses."""
    return get(method).layout


def threads(method: str, threads: int | None) -> dict:
    """``{"threads": threads}`` for a method that has the setting (None, or a method without it: {})."""
    if threads is None or "threads" not in {f.name for f in dataclasses.fields(get(method).Params)}:
        return {}
    return {"threads": threads}


def series(methods: tuple = (), main_only: bool = False) -> list[tuple[str, str, dict]]:
    """(label, method, params) of every run a study compares side by side: each built-in method's
    :attr:`Method.series` (``main_only``: its first setting alone) in the registry's order, then each
    plugin named in ``methods`` with its defaults; ``methods``: only these methods' runs."""
    out = []
    for name, m in methods_by_name(methods).items():
        settings = m.series[:1] if main_only else m.series
        out += [(m.display(make_params(name, **p)), name, dict(p)) for p in settings]
    return out


def methods_by_name(names: tuple = ()) -> dict[str, Method]:
    """The built-in methods, then the plugins of ``names``; only ``names`` if any is given (each must exist)."""
    chosen = {k: m for k, m in all_methods().items() if m.built_in}
    chosen.update({n: get(n) for n in names if n not in chosen})
    return {k: m for k, m in chosen.items() if not names or k in names}


def converges(method: str) -> bool:
    """Whether ``method`` converges to the inviscid continuum as n grows (:attr:`Method.converges`)."""
    return get(method).converges


def label(method: str, **params) -> str:
    """The paper's name of a run's method: ``Euler(0.05)``, ``SPAM_M``."""
    return get(method).display(make_params(method, **params))


def reference_key(method: str, **params) -> str:
    """The key of the paper's Table I rows for a run (``euler-0.05``)."""
    return get(method).reference_key(make_params(method, **params))
