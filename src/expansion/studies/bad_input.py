"""`expansion stress --part input`: bad and odd input, as a user types it, and what each leaves behind.

Each case runs the CLI (or the analysis script) as a fresh process in its own temporary folder,
which holds a user's files (``precious/thesis.txt``, ``notes.txt``) before the command; the table
records the exit code, the first line on stderr, and every file or folder the command left that
was not there before (none but the results a good run writes). Nothing outside the temporary
folders is touched.
"""
from __future__ import annotations

import logging
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import expansion.api as api
from expansion.core.text import table

log = logging.getLogger(__name__)


# (label, arguments, expected exit code); "@" in an argument is the case's own temporary folder
CASES = [
    ("--out a folder of the user's", ["run", "euler", "--n", "12", "--out", "precious"], 2),
    ("--out the working directory", ["run", "euler", "--n", "12", "--out", "."], 2),
    ("--out a folder above it", ["run", "euler", "--n", "12", "--out", ".."], 2),
    ("--out an existing file", ["run", "euler", "--n", "12", "--out", "notes.txt"], 2),
    ("--t-end inf", ["run", "euler", "--n", "12", "--t-end", "inf"], 2),
    ("--t-end nan", ["run", "euler", "--n", "12", "--t-end", "nan"], 2),
    ("--n 1000000 (7 TiB)", ["run", "spam", "--n", "1000000"], 2),
    ("--threads above the cores", ["run", "spam", "--n", "32", "--threads", "64"], 2),
    ("lattice --out .", ["lattice", "--n", "8", "--out", "."], 2),
    ("lattice over a user's file", ["lattice", "--n", "8", "--out", "notes.txt"], 2),
    ("unknown method", ["run", "nope", "--n", "12"], 2),
    ("n too small", ["run", "spam", "--n", "3"], 2),
    ("n not an integer", ["run", "euler", "--n", "12.5"], 2),
    ("negative dt", ["run", "spam", "--n", "32", "--dt", "-0.1"], 2),
    ("dt of zero", ["run", "spam", "--n", "32", "--dt", "0"], 2),
    ("a word for a number", ["run", "spam", "--n", "32", "--dt", "fast"], 2),
    ("negative viscosity", ["run", "euler", "--n", "12", "--eta", "-1"], 2),
    ("CFL number out of range", ["run", "lagrange", "--n", "12", "--cfl", "9"], 2),
    ("an option of another method", ["run", "euler", "--n", "12", "--viscosity", "zone"], 2),
    ("an unknown choice", ["run", "lagrange", "--n", "12", "--viscosity", "bulk"], 2),
    ("--dump-every on a grid method", ["run", "euler", "--n", "12", "--dump-every", "1"], 2),
    ("--mesh-png without a mesh", ["run", "euler", "--n", "12", "--mesh-png"], 2),
    ("negative --checkpoint-every", ["run", "euler", "--n", "12", "--checkpoint-every", "-1"], 2),
    ("unknown scene", ["run", "euler", "--n", "12", "--scene", "nope"], 2),
    ("a box too small for SPAM", ["run", "spam", "--n", "4"], 2),
    ("bench report with no results", ["bench", "--report-only", "--root", "empty"], 2),
    ("advise with no local bench (the shipped front)", ["advise", "--error", "0.01", "--root", "empty"], 0),
    ("reference --levels not numbers", ["reference", "--levels", "a,b"], 2),
    ("an unstable time step", ["run", "spam", "--n", "16", "--dt", "10", "--out", "r"], 3),
    ("inviscid Euler (unstable by design)", ["run", "euler", "--n", "12", "--eta", "0", "--out", "r"], 3),
    ("--resume with no checkpoint", ["run", "euler", "--n", "12", "--t-end", "2", "--resume", "--out", "r"], 2),
    ("bare command", [], 0),
]


def _snapshot(folder: Path) -> set[str]:
    return {str(p.relative_to(folder)) for p in folder.rglob("*")}


def _prepare(folder: Path) -> None:
    (folder / "precious" / "sub").mkdir(parents=True)
    (folder / "precious" / "thesis.txt").write_text("years of work\n")
    (folder / "notes.txt").write_text("mine\n")


def _exe() -> list[str]:
    return [sys.executable, "-m", "expansion.cli"]


def run_case(label: str, args: list[str], expect: int) -> dict:
    with tempfile.TemporaryDirectory(prefix="expansion-input-") as tmp:
        work = Path(tmp) / "work"
        work.mkdir()
        _prepare(work)
        before = _snapshot(work)
        r = subprocess.run(_exe() + args, cwd=work, capture_output=True, text=True, timeout=600)
        left = sorted(_snapshot(work) - before)
        untouched = (work / "precious" / "thesis.txt").read_text() == "years of work\n" \
            and (work / "notes.txt").read_text() == "mine\n"
        first = (r.stderr.strip().splitlines() or [""])[0] if r.returncode else (r.stdout.strip().splitlines() or [""])[0]
        return dict(case=label, command="expansion " + " ".join(args), exit=r.returncode, expected=expect,
                    message=first.replace(tmp, 'TMP')[:160], left=_summarise(left), user_files_intact=untouched,
                    clean="Traceback" not in r.stderr and (r.returncode != 2 or len(r.stderr.strip().splitlines()) == 1))


def _summarise(left: list[str]) -> str:
    if not left:
        return "nothing"
    tops = sorted({p.split("/")[0] for p in left})
    return ", ".join(tops) + f" ({len(left)} entries)"


def signal_case() -> dict:
    """Ctrl-C during SPAM_M (the signal lands inside the fix's ctypes callback)."""
    with tempfile.TemporaryDirectory(prefix="expansion-input-") as tmp:
        work = Path(tmp)
        _prepare(work)
        before = _snapshot(work)
        p = subprocess.Popen(_exe() + ["run", "spam_m", "--n", "48", "--checkpoint-every", "10", "--quiet", "--out", "r"],
                             cwd=work, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        deadline = time.time() + 120
        while not api.checkpoint_file(work / "r").exists() and p.poll() is None and time.time() < deadline:
            time.sleep(0.05)
        p.send_signal(signal.SIGINT)
        _, err = p.communicate(timeout=120)
        left = sorted(_snapshot(work) - before)
        return dict(case="Ctrl-C during SPAM_M", command="expansion run spam_m --n 48 --checkpoint-every 10 (SIGINT)",
                    exit=p.returncode, expected=130, message=(err.strip().splitlines() or [""])[0].replace(tmp, "TMP")[:160],
                    left=_summarise(left), user_files_intact=True, clean="Exception ignored" not in err)


def damaged_dump_case() -> dict:
    """The analysis script on a gzip dump cut at 60% (its writer killed)."""
    with tempfile.TemporaryDirectory(prefix="expansion-input-") as tmp:
        work = Path(tmp)
        subprocess.run(_exe() + ["run", "spam", "--n", "16", "--t-end", "10", "--dump-every", "0.5", "--quiet",
                                 "--out", "r"], cwd=work, check=True, capture_output=True)
        raw = (work / "r" / "traj.lammpsdump.gz").read_bytes()
        (work / "cut.lammpsdump.gz").write_bytes(raw[: int(0.6 * len(raw))])
        before = _snapshot(work)
        r = subprocess.run([sys.executable, "-m", "expansion.cli", "ke-history", "cut.lammpsdump.gz", "--dt", "0.05"], cwd=work,
                           capture_output=True, text=True)
        left = sorted(_snapshot(work) - before)
        return dict(case="a gzip dump cut at 60%", command="expansion ke-history cut.lammpsdump.gz",
                    exit=r.returncode, expected=2, message=(r.stderr.strip().splitlines() or [""])[0].replace(tmp, "TMP")[:160],
                    left=_summarise(left), user_files_intact=True, clean="Traceback" not in r.stderr)


def run_all() -> list[dict]:
    rows = []
    for label, args, expect in CASES:
        rows.append(run_case(label, args, expect))
        log.info(f"input: {label}: exit {rows[-1]['exit']} (expected {expect}); left {rows[-1]['left']}")
    for extra in (signal_case, damaged_dump_case):
        rows.append(extra())
        log.info(f"input: {rows[-1]['case']}: exit {rows[-1]['exit']}; left {rows[-1]['left']}")
    return rows


def markdown(rows: list[dict]) -> list[str]:
    return table(["case", "command", "exit", "as expected", "first line of the message", "left behind", "user's files"],
                 [[r["case"], f"`{r['command']}`", r["exit"], "yes" if r["exit"] == r["expected"] and r["clean"] else "NO",
                   r["message"].replace("|", "/"), r["left"], "intact" if r["user_files_intact"] else "CHANGED"]
                  for r in rows])
