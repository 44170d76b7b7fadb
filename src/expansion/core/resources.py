"""Where the package's own files are: the LAMMPS decks and the analysis scripts, in a wheel or in a
source checkout.

The canonical copies live at the top of the repository, ``lammps_inputs/`` (for a LAMMPS user
running plain ``lmp``) and ``analysis/`` (scripts a user runs on finished runs). A wheel carries
them as package data built from those folders (``setup.py``'s build step copies them into
``expansion/lammps_inputs/`` and ``expansion/analysis_scripts/``; docs/decisions.md); an editable
install or a checkout on ``sys.path`` reads the top-level folders themselves. Nothing else in the
package knows either path.
"""
from __future__ import annotations

import hashlib
import json
import os
from pathlib import Path

from expansion.core.errors import InputError
from expansion.core.record import atomic_write

PACKAGE = Path(__file__).resolve().parents[1]           # .../expansion
_CHECKOUT = PACKAGE.parents[1]                          # the repository, if PACKAGE is its src/expansion
PACKAGED = {"decks": "lammps_inputs", "analysis": "analysis_scripts"}   # in the wheel, under expansion/
TOP_LEVEL = {"decks": "lammps_inputs", "analysis": "analysis"}         # in the repository


def checkout() -> Path | None:
    """The source checkout this package runs from (an editable install), or None (a wheel)."""
    src = _CHECKOUT / "src" / "expansion"
    return _CHECKOUT if src == PACKAGE and (_CHECKOUT / TOP_LEVEL["decks"]).is_dir() else None


def folder(kind: str) -> Path:
    """The folder of the package's ``kind`` of files ("decks" or "analysis"): the wheel's copy, else
    the checkout's; FileNotFoundError, naming both places, if neither exists."""
    packaged = PACKAGE / PACKAGED[kind]
    if packaged.is_dir():
        return packaged
    repo = checkout()
    if repo is not None:
        return repo / TOP_LEVEL[kind]
    raise FileNotFoundError(f"the package's {TOP_LEVEL[kind]} files are missing: neither {packaged} (a wheel) nor a "
                            "source checkout's top-level folder exists; reinstall expansion")


def decks() -> Path:
    """The LAMMPS decks (``in.spam``, ``in.spam_m``, their includes)."""
    return folder("decks")


def files(kind: str) -> list[Path]:
    """The files of ``kind`` a user is given (``expansion decks``), without caches."""
    return sorted(p for p in folder(kind).iterdir() if p.is_file() and not p.name.startswith((".", "__")))


EXPORT_MARKER = ".expansion-files.json"   # in each exported folder: name -> sha256 of what was written


def export(out: str | os.PathLike) -> list[Path]:
    """Copy the decks and the analysis scripts into ``out/lammps_inputs/`` and ``out/analysis/``
    (``expansion decks``: what a plain-``lmp`` user needs, wherever the package is installed).

    Nothing is deleted. A file already there is left if it is the same, replaced (by a rename) only
    if it is unchanged since this command wrote it (its hash in the folder's marker), and otherwise
    the whole export is refused before anything is written (InputError): the user's edits are kept.
    Returns the files written."""
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise InputError(f"--out {out} is a file; give a folder")
    plan = []
    for kind in ("decks", "analysis"):
        target = out / TOP_LEVEL[kind]
        if target.exists() and not target.is_dir():
            raise InputError(f"{target} is a file; it would be the folder of the {TOP_LEVEL[kind]} files")
        written = _marker(target)
        for f in files(kind):
            data = f.read_bytes()
            dest = target / f.name
            if dest.is_file():
                have = _digest(dest.read_bytes())
                if have == _digest(data):
                    continue
                if written.get(f.name) != have:
                    raise InputError(f"refusing to replace {dest}: it is not the copy expansion wrote there (an edit "
                                     "of yours?); move it away or choose another --out")
            elif dest.exists():
                raise InputError(f"refusing to replace {dest}: it is not a file")
            plan.append((target, dest, data))
    done = []
    for target, dest, data in plan:
        target.mkdir(parents=True, exist_ok=True)
        atomic_write(dest, lambda fh, data=data: fh.write(data), binary=True)
        if dest.suffix == ".py":
            os.chmod(dest, 0o755)
        marker = _marker(target)
        marker[dest.name] = _digest(data)
        atomic_write(target / EXPORT_MARKER, lambda fh, m=marker: fh.write(json.dumps(m, indent=1, sort_keys=True)))
        done.append(dest)
    return done


def _digest(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


def _marker(folder: Path) -> dict:
    try:
        got = json.loads((folder / EXPORT_MARKER).read_text())
        return got if isinstance(got, dict) else {}
    except (OSError, ValueError):
        return {}
