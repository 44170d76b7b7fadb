"""Results folders that never cost a user a file.

Rules (the program deletes only what it created, and proves it first):

* Every results folder carries a marker, ``.expansion-results.json``, that
  lists the files the program wrote into it. An existing ``out`` may be
  replaced only if it holds a valid marker and nothing the marker does not
  list (or if it is an empty folder); anything else is refused before any
  work, and so are ``/``, the home folder, the working directory and every
  folder above it.
* A run writes into a hidden staging folder beside ``out``
  (``.NAME.stage-XXXXXXXX``, with a marker naming its process). A finished
  result replaces ``out`` by renames: the old folder is renamed aside, the new
  one renamed in, and only then are the files the old marker lists removed,
  so at every instant one complete result is on disk. Staging folders of
  processes that died (SIGKILL) are recognised by their marker and removed by
  the next run into the same ``out``.
* One run at a time per ``out``: :class:`OutputLock` holds an exclusive
  ``flock`` on ``.NAME.lock`` beside it; a second run is told who holds it.
* Folders a run creates for ``out``'s parents are removed again if the run
  fails before writing anything into them.
"""
from __future__ import annotations

import errno
import fcntl
import json
import os
import shutil
import socket
import sys
import tempfile
import time
from pathlib import Path

from expansion.core.errors import InputError
from expansion.core.record import atomic_write

MARKER = ".expansion-results.json"
STAGE_MARKER = ".expansion-stage.json"
TOOL = "expansion"


# -- what may be replaced ------------------------------------------------------------------

def _forbidden(out: Path) -> str | None:
    """Why ``out`` may never be a results folder, or None."""
    out = out.resolve()
    if out == Path(out.anchor):
        return "it is the file-system root"
    home = Path.home().resolve()
    if out == home:
        return "it is the home folder"
    cwd = Path.cwd().resolve()
    if out == cwd or out in cwd.parents:
        return "it is the working directory or a folder above it"
    return None


def read_marker(folder: Path) -> dict | None:
    """The marker of a results folder this program wrote, or None."""
    try:
        meta = json.loads((Path(folder) / MARKER).read_text())
    except (OSError, ValueError):
        return None
    if not isinstance(meta, dict) or meta.get("tool") != TOOL or not isinstance(meta.get("files"), list):
        return None
    return meta


def foreign_entries(folder: Path) -> list[str]:
    """Entries of ``folder`` that its marker does not list (all of them if it has no marker)."""
    meta = read_marker(folder)
    ours = set(meta["files"]) | {MARKER} if meta else set()
    return sorted(p.name for p in Path(folder).iterdir() if p.name not in ours)


DUMP = "traj.lammpsdump.gz"          # LAMMPS's gzip text dump
H5MD = "traj.h5md"                   # the driver's H5MD trajectory
DUMPS = (DUMP, H5MD)
DOUBLE_COLUMNS = ("v_xd", "v_yd", "v_vxd", "v_vyd")   # x, y, vx, vy in double precision, in either trajectory


def check_out(out: Path, shown: str | None = None, dump: str | None = None) -> None:
    """Refuse ``out`` (InputError) unless a results folder may be written or replaced there;
    ``shown`` is the folder as the user wrote it, for the message. A results folder is not replaced
    by a run that would not write again what it holds beyond the record: its trajectory (unless
    the new run writes the same ``dump`` file) and the files an analysis added (:func:`add_to_marker`)."""
    out = Path(out)
    name = shown or str(out)
    why = _forbidden(out)
    if why:
        raise InputError(f"refusing to write results to {name}: {why}")
    if out.is_symlink() or (out.exists() and not out.is_dir()):
        raise InputError(f"refusing to write results to {name}: it exists and is not a folder")
    if out.is_dir():
        foreign = foreign_entries(out)
        if foreign:
            listed = ", ".join(foreign[:3]) + (", ..." if len(foreign) > 3 else "")
            what = "holds files expansion did not write" if read_marker(out) else \
                f"is not a results folder written by expansion (no {MARKER})"
            raise InputError(f"refusing to replace {name}: it {what} ({listed}); choose another --out "
                             "or move them away yourself")
        meta = read_marker(out) or {}
        kept = sorted(set(meta.get("added", [])) | ((set(DUMPS) & set(meta.get("files", []))) - {dump}))
        if kept:
            raise InputError(f"refusing to replace {name}: it holds {', '.join(kept)}, which this run would not "
                             "write again; choose another --out or move them away yourself")
    probe = out.parent
    while not probe.exists():
        probe = probe.parent
    if not probe.is_dir() or not os.access(probe, os.W_OK | os.X_OK):
        raise InputError(f"cannot write results to {name}: {probe} is not a writable folder")


def write_marker(folder: Path, meta: dict | None = None) -> None:
    """Mark ``folder`` as written by this program, listing every file now in it."""
    folder = Path(folder)
    files = sorted(p.name for p in folder.iterdir() if p.name != MARKER)
    body = dict(tool=TOOL, files=files, written=time.strftime("%Y-%m-%dT%H:%M:%S"), **(meta or {}))
    atomic_write(folder / MARKER, lambda f: f.write(json.dumps(body, indent=2) + "\n"))


def add_to_marker(folder: Path, name: str) -> None:
    """Record that the program added file ``name`` to the results folder (e.g. an analysis output)."""
    meta = read_marker(folder)
    if meta is None:
        return
    if name not in meta["files"] or name not in meta.get("added", []):
        meta["files"] = sorted(set(meta["files"]) | {name})
        meta["added"] = sorted(set(meta.get("added", [])) | {name})   # protected: check_out
        atomic_write(Path(folder) / MARKER, lambda f: f.write(json.dumps(meta, indent=2) + "\n"))


def replace_folder(new: Path, out: Path) -> list[str]:
    """Move the finished folder ``new`` to ``out`` by renames; return what could not be removed.

    The old ``out`` (if any) is renamed aside first, then ``new`` renamed in; only then are the
    files listed in the old marker deleted. Anything the old folder holds that the marker does
    not list (a file added while the run went on) is kept in the aside folder, and named.
    """
    new, out = Path(new), Path(out)
    aside = None
    if out.exists():
        if not any(out.iterdir()):
            out.rmdir()
        else:
            aside = Path(tempfile.mkdtemp(prefix=f".{out.name}.old-", dir=out.parent))
            os.replace(out, aside / "results")
    os.replace(new, out)
    if aside is None:
        return []
    old = aside / "results"
    meta = read_marker(old)
    for name in (meta["files"] if meta else []) + [MARKER]:
        p = old / name
        if p.is_file() and not p.is_symlink():
            p.unlink()
    try:
        old.rmdir()
        aside.rmdir()
        return []
    except OSError:
        return [str(old)]


def install(files: dict[str, bytes], out: Path, meta: dict | None = None) -> list[str]:
    """Write a results folder made elsewhere (``files``: name -> bytes, e.g. what a cluster worker
    sent) into ``out`` by the path every run takes: parents made, ``out`` checked and locked, the
    files written into a staging folder, marked, renamed in (:func:`replace_folder`); return what
    :func:`replace_folder` could not remove."""
    out = Path(out)
    created = make_parents(out)
    try:
        with OutputLock(out):
            check_out(out, dump=next((d for d in DUMPS if d in files), None))
            stage = make_stage(out)
            try:
                record = stage / "record"
                record.mkdir()
                for name, data in files.items():
                    if name != Path(name).name or name in (MARKER, STAGE_MARKER):
                        raise InputError(f"{out}: refusing a sent file named {name!r}")
                    atomic_write(record / name, lambda f, d=data: f.write(d), binary=True)
                write_marker(record, meta)
                return replace_folder(record, out)
            finally:
                shutil.rmtree(stage, ignore_errors=True)
    except BaseException:
        remove_if_empty(created)
        raise


# -- parents, staging folders ----------------------------------------------------------------

def make_parents(out: Path) -> list[Path]:
    """Create ``out``'s missing parent folders; return those created (deepest last)."""
    created = []
    missing = [p for p in reversed(Path(out).parents) if not p.exists()]
    for p in missing:
        try:
            p.mkdir()
            created.append(p)
        except FileExistsError:
            pass
        except OSError as exc:
            remove_if_empty(created)
            raise InputError(f"cannot write results to {out}: {exc.strerror or exc}") from None
    return created


def remove_if_empty(folders: list[Path]) -> None:
    """Remove the folders a run created, deepest first, where they are still empty."""
    for p in reversed(folders):
        try:
            p.rmdir()
        except OSError:
            break


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def make_stage(out: Path) -> Path:
    """A fresh hidden staging folder beside ``out``, marked with this process; stale ones of dead
    processes on this host are removed first (their marker proves they are ours)."""
    out = Path(out)
    host = socket.gethostname()
    for old in out.parent.glob(f".{out.name}.stage-*"):
        try:
            who = json.loads((old / STAGE_MARKER).read_text())
        except (OSError, ValueError):
            continue
        if who.get("tool") == TOOL and who.get("host") == host and not _alive(int(who.get("pid", -1))):
            shutil.rmtree(old, ignore_errors=True)
    stage = Path(tempfile.mkdtemp(prefix=f".{out.name}.stage-", dir=out.parent)).resolve()
    (stage / STAGE_MARKER).write_text(json.dumps(dict(tool=TOOL, pid=os.getpid(), host=host)) + "\n")
    return stage


# -- one run per results folder ----------------------------------------------------------------

class OutputLock:
    """An exclusive lock on results folder ``out`` for the life of a run (``with OutputLock(out):``).

    An ``flock`` on ``.NAME.lock`` beside ``out``, which the kernel releases if the process dies;
    the file says who holds it and is removed on release.
    """

    def __init__(self, out: Path):
        self.out = Path(out)
        self.path = self.out.parent / f".{self.out.name}.lock"
        self.fd = None

    def __enter__(self):
        while True:
            fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError as exc:
                holder = _read_fd(fd)
                os.close(fd)
                if exc.errno in (errno.EAGAIN, errno.EACCES):
                    raise InputError(f"{self.out} is in use by another run ({holder or 'unknown'}); "
                                     "wait for it to finish or choose another --out") from None
                raise
            try:  # the file we locked may have been removed by its previous holder meanwhile
                same = os.fstat(fd).st_ino == os.stat(self.path).st_ino
            except FileNotFoundError:
                same = False
            if same:
                break
            os.close(fd)
        info = f"pid {os.getpid()} on {socket.gethostname()}, `{' '.join(sys.argv)}`, " \
               f"started {time.strftime('%Y-%m-%d %H:%M:%S')}"
        os.ftruncate(fd, 0)
        os.write(fd, info.encode())
        self.fd = fd
        return self

    def __exit__(self, *exc):
        if self.fd is not None:
            try:
                os.unlink(self.path)
            except FileNotFoundError:
                pass
            os.close(self.fd)
            self.fd = None


def _read_fd(fd: int) -> str:
    try:
        os.lseek(fd, 0, os.SEEK_SET)
        return os.read(fd, 4096).decode(errors="replace").strip()
    except OSError:
        return ""
