"""`expansion run|overview|lattice|decks|ke-history|table1|figures|stress|bench|reference|advise`: parse, call the API.

The CLI checks nothing itself: every check lives in :mod:`expansion.api` (one path for the CLI and
Python). Exit codes: 0 done; 2 bad input (one line on stderr, nothing written); 3 the run went
unstable (its history is kept; the message says when and why); 130 interrupted (Ctrl-C or SIGTERM;
no result written, checkpoints kept for ``--resume``); 1 an internal error (one line: a plugin's,
naming the plugin, or a bug of ours, please report it). ``--traceback`` (any command) shows the
whole traceback of an internal error instead of its one line.
"""
from __future__ import annotations

import argparse
import dataclasses
import logging
import signal
import sys
import traceback
import warnings

from tqdm import tqdm

import expansion.api as api
from expansion.core import params as options
from expansion.core import log, runtime
from expansion.core import resources
from expansion.core.errors import ExpansionWarning, InputError, PluginError
from expansion.core.record import to_json
from expansion.core.reference import comparison_lines
from expansion.core.scene import DUMP_FORMATS, SCENES, Scene
from expansion.core.text import number
from expansion.methods.lammps import decks
from expansion.methods.lammps.runner import LammpsUnavailable, mpi_rank
from expansion.studies.bench.main import PARTS, run_bench
from expansion.studies.table1 import run_table
from expansion.studies.disorder import run_disorder
from expansion.studies.envelope import run_envelope
from expansion.studies.publish import publish
from expansion.studies.lagrange_failure import run_failure
from expansion.studies.stress import run_stress
from expansion.studies.figures import make_figures
from expansion.studies.verify import run_verify
from expansion.studies.report import write_report
from expansion.studies.overview import run_overview
from expansion.studies import reference_study
from expansion.studies import warmup
from expansion.studies.bench.advise import advise, ship

EXIT_OK, EXIT_INTERNAL, EXIT_USAGE, EXIT_UNSTABLE, EXIT_INTERRUPT = 0, 1, 2, 3, 130


class _Parser(argparse.ArgumentParser):
    """argparse, but an error is one line (InputError), not usage plus a line."""

    def error(self, message):
        raise InputError(message)


def _integer(s: str) -> int:
    try:
        return int(s)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer, got {s!r}") from None


def _at_least_one(s: str) -> int:
    k = _integer(s)
    if k < 1:
        raise argparse.ArgumentTypeError(f"expected a whole number >= 1, got {s!r}")
    return k


def _names(text: str) -> tuple:
    """Comma-separated method names, each checked (an unknown or broken one: one line, exit 2)."""
    names = tuple(n for n in text.split(",") if n)
    for n in names:
        api.get(n)
    return names


def _number(s: str) -> float:
    try:
        return float(s)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {s!r}") from None


def _flag(name: str) -> str:
    return "--" + name.replace("_", "-")


def _method_parser(method) -> _Parser:
    """A parser whose flags are the fields of the method's Params (help and choices from their metadata)."""
    p = _Parser(prog=f"expansion run {method.name}", add_help=False)
    kinds = options.kinds(method.Params)
    for f in dataclasses.fields(method.Params):
        kind, meta = kinds[f.name], f.metadata
        if kind is bool:
            p.add_argument(_flag(f.name), dest=f.name, action=argparse.BooleanOptionalAction, default=f.default)
        else:
            conv = {int: _integer, float: _number}.get(kind, str)
            p.add_argument(_flag(f.name), dest=f.name, type=conv, default=f.default, choices=meta.get("choices"))
    return p


def _methods_help() -> str:
    lines = ["methods and their options ([default] (choices): meaning):"]
    for m in api.methods().values():
        lines.append(f"  {m.name}: {m.summary}" + ("" if m.origin == "built-in" else f" [plugin: {m.origin}]"))
        lines += [f"      {line}" for line in options.describe(m.Params)]
    return "\n".join(lines)


def build_parser() -> _Parser:
    p = _Parser(prog="expansion", description="Particle and grid methods on the irreversible expansions "
                "of Hoover, Posch, Castillo and Hoover, J. Stat. Phys. 100 (2000) 313.")
    sub = p.add_subparsers(dest="command", parser_class=_Parser, metavar="COMMAND")
    _add_run(sub)
    _add_studies(sub)
    _add_bench(sub)
    _add_docs(sub)
    _add_reference(sub)
    _add_files(sub)
    for command in sub.choices.values():
        talk = command.add_mutually_exclusive_group()
        talk.add_argument("-v", "--verbose", action="store_true", help="more messages (the debug ones too)")
        talk.add_argument("-q", "--quiet", action="store_true",
                          help="only warnings and errors (and the command's result); no progress bar")
        command.add_argument("--traceback", action="store_true",
                             help="on an internal error (a bug, or a plugin's), print the whole traceback")
    return p


def _add_run(sub) -> None:
    """`expansion run METHOD --n N ...`."""
    r = sub.add_parser("run", help="run one method on one scene", epilog=_methods_help(),
                       formatter_class=argparse.RawDescriptionHelpFormatter,
                       description="Run METHOD at size n on a scene and write summary.json and history.csv "
                       "to results/<scene>/<tag>-n<n>/ (the tag names the method and any non-default "
                       "setting). The table1 scene stops once the first minimum of the hydrodynamic kinetic "
                       "energy K(t) is confirmed. Exit codes: 0 ok, 2 bad input, 3 unstable, 130 interrupted, "
                       "1 internal error.")
    r.add_argument("method", help=", ".join(api.methods()) + " (options below; `expansion methods` lists them)")
    r.add_argument("--n", type=_integer, required=True,
                   help="particles per side (N = n^2) or grid zones per side; at least 4")
    r.add_argument("--scene", default="table1", choices=sorted(SCENES), help="what to record [table1]")
    r.add_argument("--t-end", type=_number, default=None,
                   help="run to this time (time units) instead of the scene's stop rule")
    r.add_argument("--dump-every", type=_number, default=None,
                   help="write a trajectory frame every DT time units (particle methods; see --dump-format)")
    r.add_argument("--dump-format", choices=DUMP_FORMATS, default=None,
                   help=f"h5md: traj.h5md, written by the driver through MDAnalysis's H5MD writer (the "
                   f"double-precision columns too; read about ten times faster); lammps: LAMMPS's gzip text "
                   f"dump traj.lammpsdump.gz, as plain lmp writes it [{Scene(name='x').dump_format}]")
    r.add_argument("--max-drift", type=_number, default=None,
                   help=f"stop the run as unstable once its total energy drifts by more than this fraction of its "
                   f"first value [{Scene(name='x').max_drift:g}]")
    r.add_argument("--checkpoint-every", type=_number, default=None,
                   help="save a checkpoint every T time units beside the results folder (every method)")
    r.add_argument("--resume", action="store_true",
                   help="continue an interrupted run from its checkpoint (same options as before)")
    r.add_argument("--k-every", type=_integer, default=None,
                   help="particle methods: evaluate K at every K-th sample and at every sample around its turns, "
                   "keeping only those [table1: 4; other scenes: 1, every sample]")
    r.add_argument("--mesh-png", action="store_true",
                   help="save the initial and final mesh as PNGs (lagrange)")
    r.add_argument("--out", default=None,
                   help="results folder [results/<scene>/<tag>-n<n>]; an existing folder is replaced only if "
                   "expansion wrote it")
    r.add_argument("--json", action="store_true", help="print the summary as one JSON object on stdout")
    r.add_argument("--compare", action="store_true", help="print the extrema beside the paper's Table I")



def _add_studies(sub) -> None:
    """`overview`, `lattice`, `table1`, `figures`, `stress`."""
    sub.add_parser("overview", help="every method at a modest size beside the paper, and one K(t) plot (make run)",
                   description="SPAM and SPAM_M at N = 64^2, Euler at both viscosities, Lagrange and fv at "
                   "V = 48^2 on the Table I scene (finished runs of the same code are reused); the extrema "
                   "beside the paper's and results/overview.png, K/M against t/L for all of them.")
    lat = sub.add_parser("lattice", help="write the initial mapped lattice as a LAMMPS data file (for lmp)",
                         description="The equal-mass mapped n x n lattice of docs/physics.md 2 as a LAMMPS data file "
                         "(in.spam also builds it itself).")
    lat.add_argument("--n", type=_integer, required=True, help="particles per side (N = n^2), at least 4")
    lat.add_argument("--out", required=True, help="data file to write (an existing file only if expansion wrote it)")
    t1 = sub.add_parser("table1", help="run every row of Table I and extrapolate to the continuum limit",
                        description="Every Table I row (SPAM, SPAM_M at n = 32..256; Euler(0.05), Euler(0.10), "
                        "Lagrange and fv at V = 12^2..192^2) with default settings, largest first, on --jobs cores "
                        "(one row per core, a particle row on one thread; with --jobs 1, one row at a time, a particle "
                        "row on its default two threads); finished rows of the same "
                        "code are reused. Writes results/table1.md and .csv beside the paper, and each method's "
                        "extrapolation to 1/L = 0 against the continuum reference.")
    t1.add_argument("--quick", action="store_true", help="only the rows that take seconds (N <= 64^2, V <= 48^2)")
    t1.add_argument("--extended", action="store_true",
                    help="add 384^2 to the grid methods and 512^2 to the particle methods (these on 2 MPI ranks)")
    t1.add_argument("--paste", metavar="FILE", default=None,
                    help="also paste the compact results table into FILE between its table1 markers (the README)")
    t1.add_argument("--methods", default="", metavar="NAMES",
                    help="comma-separated methods whose rows to run (a plugin's too: `expansion methods`) [all built-in]")
    t1.add_argument("--force", action="store_true", help="rerun rows whose results exist")
    t1.add_argument("--reuse-stale", action="store_true", help="reuse finished rows of other code versions too")
    t1.add_argument("--jobs", type=_integer, default=2, help="rows run at once [2]")
    t1.add_argument("--scheduler", default=None, metavar="ADDRESS", help="run the rows on the Dask cluster of this scheduler (tcp://HOST:PORT; `local`: a LocalCluster of --jobs one-thread workers); results are written here (docs/cluster.md)")
    t1.add_argument("--mpi-ranks", type=_integer, default=None, metavar="K",
                    help="every particle row on K MPI ranks (LAMMPS's own MPI, one thread each) "
                    "[1; the --extended 512^2 rows 2]")
    t1.add_argument("--root", default="results", help="results folder [results]")
    vf = sub.add_parser("verify", help="every method against an exact answer: the double shock tube's ladder, the free "
                        "expansion -> results/verify/",
                        description="riemann: every method on a ladder of sizes (grids 32^2-256^2, particles 32^2-256^2) "
                        "on the periodic double shock tube, its L1 errors of rho, u and P and K(t)/M against the exact "
                        "solution, the observed orders, each shock against the Rankine-Hugoniot jump and its width, and "
                        "the profiles beside the exact ones -> results/verify/RIEMANN.md, riemann.csv, riemann.png. "
                        "free-expansion: every method at 64^2 and 128^2 to 2 tau: the entropy's rise against ln 4, the "
                        "energy drift, what the vacuum treatment adds or moves, the front against the exact "
                        "rarefaction -> results/verify/FREE_EXPANSION.md. Finished runs of the same code are reused.")
    vf.add_argument("--scene", choices=("riemann", "free-expansion"), default="riemann", help="which scene [riemann]")
    vf.add_argument("--quick", action="store_true", help="only the sizes that take seconds (64^2 and below)")
    vf.add_argument("--methods", default="", metavar="NAMES", help="only these methods' rows (a plugin's too) [the five]")
    vf.add_argument("--jobs", type=_integer, default=2, help="rows run at once [2]")
    vf.add_argument("--force", action="store_true", help="rerun rows whose results exist")
    vf.add_argument("--reuse-stale", action="store_true", help="reuse finished rows of other code versions too")
    vf.add_argument("--scheduler", default=None, metavar="ADDRESS", help="run the rows on a Dask cluster (docs/cluster.md)")
    vf.add_argument("--root", default="results", help="results folder [results]")
    fg = sub.add_parser("figures", help="regenerate the paper's figures into results/figures (PNG) and REPORT.md",
                        description="Figs. 1 and 3-8 and a convergence plot into results/figures/, and the generated "
                        "results/REPORT.md (its verdicts computed from the numbers beside them); runs what is missing, "
                        "reuses the Table I rows.")
    fg.add_argument("--root", default="results", help="results folder [results]")
    st = sub.add_parser("stress", help="numerical stability stress tests -> results/stress/STRESS.md",
                        description="Small sizes: the largest stable time step (CFL number) of each method by "
                        "bisection, dissipation off, 10 tau runs, perturbed initial states; with --part input, the "
                        "table of bad and odd input (each case a fresh process: exit code, message, what was left); "
                        "with --part envelope, every method beyond Table I's sizes and times (grids to 384^2, "
                        "particles to 256^2, long runs to 10 tau) -> ENVELOPE.md and envelope.csv.")
    st.add_argument("--root", default="results", help="results folder [results]")
    st.add_argument("--part", choices=("all", "input", "envelope", "lagrange-failure", "disorder"), default="all",
                    help="all: the stability cases; input: only the table of bad and odd input -> INPUT.md; "
                    "envelope: the size and time envelope -> ENVELOPE.md; lagrange-failure: how the pure "
                    "Lagrangian mesh fails, on one run -> lagrange-failure/FAILURE.md and failure.png; disorder: the onset of "
                    "particle disorder in SPAM against size, time step, pair style and a seeded jitter -> DISORDER.md [all]")
    st.add_argument("--n", type=_integer, default=48, help="lagrange-failure: zones per side [48]")
    st.add_argument("--full", action="store_true",
                    help="envelope, disorder: every row (up to an hour on 2 cores) instead of the quick subset (minutes)")
    st.add_argument("--force", action="store_true", help="envelope: rerun rows whose results exist")
    st.add_argument("--reuse-stale", action="store_true",
                    help="envelope, disorder: reuse finished rows of other code versions too")
    st.add_argument("--jobs", type=_integer, default=2, help="envelope, disorder: rows run at once [2]")
    st.add_argument("--scheduler", default=None, metavar="ADDRESS",
                    help="envelope, disorder: run the rows on the Dask cluster of this scheduler "
                    "(tcp://HOST:PORT, or `local`); results are written here (docs/cluster.md)")
    st.add_argument("--methods", default="", metavar="NAMES",
                    help="envelope: only these methods' rows (a plugin's too) [every built-in method]")


def methods_listing() -> str:
    """`expansion methods`: every method, its origin and summary; plugins that could not load, and why."""
    rows = [(m.name, m.origin, m.summary) for m in api.methods().values()]
    w = max(len(r[0]) for r in rows)
    o = max(len(r[1]) for r in rows)
    lines = [f"{name:{w}s}  {origin:{o}s}  {summary}" for name, origin, summary in rows]
    lines += [f"broken: {why}" for why in api.plugin_errors().values()]
    return "\n".join(lines)


def _add_docs(sub) -> None:
    """`docs`."""
    sub.add_parser("methods", help="list every method (built-in and plugins) with its origin and summary",
                   description="Every method expansion can run: the built-in ones and those installed packages "
                   "register under the entry-point group expansion.methods (docs/writing-a-method.md), each with "
                   "its origin (built-in, or the plugin's distribution and version); plugins that cannot be "
                   "loaded are listed with the cause.")
    dc = sub.add_parser("docs", help="copy the generated result pages into docs/ (validation, run time against error, reliability)",
                        description="docs/validation.md from results/table1.md and results/verify/, "
                        "docs/run-time-vs-error.md from results/bench/BENCH.md, docs/reliability.md from the pages of results/stress/ (their pictures "
                        "into docs/img/), and each method page's options table from its Params; each page keeps the "
                        "stamp its command wrote.")
    dc.add_argument("--root", default="results", help="results folder [results]")
    dc.add_argument("--docs", default="docs", help="documentation folder [docs]")


def _add_bench(sub) -> None:
    """`bench`."""
    parts = "; ".join(f"{name}: {p.help}" + ("" if p.in_all else " (not in all)") for name, p in PARTS.items())
    bn = sub.add_parser("bench", help="run time against error -> results/bench/BENCH.md",
                        description="Sweep every method over resolution (and time step) on the sinusoidal problem and "
                        "on the double shock tube, measuring wall time and the error against the continuum reference "
                        "(the fv ladder shipped with the package) or the exact solution. Writes results/bench/bench.csv, "
                        "riemann.csv, measurements.json, pareto.png and BENCH.md. Finished points of the same code are "
                        "reused. The developers' timings (a step against plain lmp, the kernels, the trajectory, the "
                        "cluster) are the timing suite in benchmarks/ (make benchmarks), not this command.")
    bn.add_argument("--root", default="results", help="results folder [results]")
    bn.add_argument("--part", choices=("all",) + tuple(PARTS), default="all", help=f"what to measure [all]; {parts}")
    bn.add_argument("--quick", action="store_true",
                    help="only the points that take seconds (N <= 32^2, V <= 48^2)")
    bn.add_argument("--force", action="store_true", help="rerun sweep points whose results exist")
    bn.add_argument("--rerun", default="", metavar="METHODS",
                    help="comma-separated methods whose sweep points run again (the others are reused), e.g. "
                    "after changing one method")
    bn.add_argument("--reuse-stale", action="store_true",
                    help="reuse finished sweep points of other code versions (their errors are computed again, "
                    "against the current reference; each row names the commit that ran it)")
    bn.add_argument("--report-only", action="store_true", help="rewrite BENCH.md and pareto.png from the files")
    bn.add_argument("--methods", default="", metavar="NAMES",
                    help="sweep: only these methods' points (a plugin's: grids 12^2-192^2 with its defaults)")
    bn.add_argument("--scheduler", default=None, metavar="ADDRESS",
                    help="sweep: run the points on the Dask cluster of this scheduler (tcp://HOST:PORT, or `local`); "
                    "each point's wall time is then its worker's (docs/cluster.md)")
    bn.add_argument("--ship", action="store_true",
                    help="copy results/bench/bench.csv into the package as the front `advise` uses on a fresh clone, "
                    "with this machine and its calibration timings (for the package's maintainers)")


def _add_files(sub) -> None:
    """`decks`, `ke-history`."""
    dk = sub.add_parser("decks", help="write the LAMMPS decks and the analysis scripts into a folder (for plain lmp)",
                        description="Copy the package's LAMMPS decks into OUT/lammps_inputs/ and its analysis scripts "
                        "into OUT/analysis/, wherever expansion is installed (a wheel carries them): then `cd OUT; "
                        "lmp -in lammps_inputs/in.spam -var n 32 -var t_end 60 -var dump_every 2` and `expansion "
                        "ke-history spam-n32.lammpsdump.gz`. Nothing is deleted; a file there is replaced only if it "
                        "is unchanged since this command wrote it.")
    dk.add_argument("--out", required=True, help="folder to write lammps_inputs/ and analysis/ into")
    kh = sub.add_parser("ke-history", help="K(t) from a trajectory (H5MD or LAMMPS dump) through MDAnalysis",
                        description="The source is a results folder of `expansion run --dump-every` (its traj.h5md "
                        "or traj.lammpsdump.gz), an H5MD file the driver wrote, or a dump that plain `lmp -in "
                        "lammps_inputs/in.spam -var dump_every DT` wrote. A results folder gives dt, h and L (its "
                        "summary.json), gets RUN_DIR/ke_history.csv and the comparison with its in-situ history; an "
                        "H5MD file holds dt, h and L; a dump takes dt and h from DUMP.info beside it (the decks "
                        "write one) or from --dt and --h, and gets DUMP.ke_history.csv. A truncated or corrupt "
                        "trajectory (its writer killed): one line naming the first bad frame, the frames before it "
                        "kept and written, exit 2.")
    kh.add_argument("source", help="a results folder (summary.json and traj.h5md or traj.lammpsdump.gz), an H5MD "
                    "file or a dump file")
    kh.add_argument("--dt", type=_number, default=None,
                    help="time step of the run [the run's summary.json, the H5MD file, or DUMP.info beside a dump]")
    kh.add_argument("--h", type=_number, default=None, help="Lucy range [the run's, the file's or DUMP.info's; else 6]")
    kh.add_argument("--out", default=None, help="CSV to write [RUN_DIR/ke_history.csv or DUMP.ke_history.csv]")
    kh.add_argument("--workers", type=_at_least_one, default=1,
                    help="MDAnalysis parallel workers (spawned processes) [1]")


def _add_reference(sub) -> None:
    """`reference`, `warmup`, `advise`."""
    rf = sub.add_parser("reference", help="the continuum yardstick: fv on a ladder of doubling grids, Richardson-extrapolated",
                        description="Run (or reuse) fv on the reference scene at each level of the ladder, extrapolate "
                        "K/M against t/L and the extrema to the continuum with the observed order, and write "
                        "results/reference/continuum.csv and .json (--install: also into the package, where the bench, "
                        "Table I and the tests read it). --show prints the shipped reference instead. The 1024^2 level "
                        "takes hours on one core; run it in the background. Each level checkpoints every L/32, and "
                        "a level interrupted earlier continues from its checkpoint.")
    rf.add_argument("--root", default="results", help="results folder [results]")
    rf.add_argument("--levels", default="64,128,256,512,1024", help="grid sizes of the ladder [64,128,256,512,1024]")
    rf.add_argument("--install", action="store_true", help="also write the result into the package (core/data)")
    rf.add_argument("--reuse-stale", action="store_true", help="reuse finished levels of other code versions")
    rf.add_argument("--partial", action="store_true",
                    help="do not run unfinished levels: each contributes the history its checkpoint holds so far "
                    "(the extrema and the pre-shock history it covers; the rest of the curve comes from the "
                    "finished levels), e.g. while the 1024^2 level runs in the background")
    rf.add_argument("--scheduler", default=None, metavar="ADDRESS",
                    help="run the missing levels on the Dask cluster of this scheduler (tcp://HOST:PORT, or `local`), "
                    "each from t = 0 (docs/cluster.md)")
    rf.add_argument("--show", action="store_true", help="print the shipped reference's extrema and provenance")
    rf.add_argument("--scene", default="table1", choices=("table1", "riemann"),
                    help="table1: the continuum of the sinusoid (the fv ladder); riemann: the double shock tube's "
                    "exact solution (its star state and wave speeds; nothing to run) [table1]")
    rf.add_argument("--json", action="store_true", help="with --show: one JSON object")
    wu = sub.add_parser("warmup", help="compile the numba kernels into the on-disk cache (make setup runs it)",
                        description="Runs each method briefly at a tiny size (nothing is written but the cache), so "
                        "numba's kernels are compiled into their on-disk cache and a user's first run does not pay for "
                        "it: the methods' defaults (the ALE included), in groups that share no kernel, side by side "
                        "in --jobs processes; --all also compiles the other variants (Lagrange's zone viscosity, "
                        "Euler's RK4, SPAM_M's smoothed motion), which otherwise compile on their first use.")
    wu.add_argument("--jobs", type=_at_least_one, default=2, help="processes compiling at once [2]")
    wu.add_argument("--all", action="store_true", dest="all_variants", help="every compiled variant, not only the defaults")
    ad = sub.add_parser("advise", help="the cheapest measured way to a given error (the bench's results, or the "
                        "front the package ships scaled to this machine)",
                        description="From results/bench/bench.csv (expansion bench) if there is one, else from the "
                        "front the package ships, its wall times scaled to this machine by a calibration of a few "
                        "seconds (cached): the cheapest method and setting whose measured error against the continuum "
                        "reference is at most --error, with its wall time; or, if none reached it, the closest. It "
                        "says where its points come from and the scale factors.")
    ad.add_argument("--error", type=_number, required=True, help="the largest acceptable relative error, e.g. 0.01")
    ad.add_argument("--scene", default="table1", choices=("table1", "riemann"),
                    help="table1: errors against the sinusoid's continuum; riemann: against the double shock tube's "
                    "exact solution (expansion bench --part riemann) [table1]")
    ad.add_argument("--quantity", default=None,
                    choices=("history", "early", "K_max", "t_max", "K_min", "t_min", "L1_rho", "L1_u", "L1_P", "K_end"),
                    help="which error [table1: history, max |K/M - K_ref/M| / max K_ref/M to t/L = 0.9 (early: to "
                    "t/L = 0.3); riemann: L1_rho, the relative L1 error of rho at t = 0.2 L (L1_u, L1_P, K_end: "
                    "|K/K_exact - 1| at the end)]")
    ad.add_argument("--root", default="results", help="results folder [results]")

def _progress_bar(enabled: bool):
    """(update(t, t_expected), close): a tqdm bar over simulated time toward the expected stop."""
    if not enabled:
        return None, lambda: None
    bar = tqdm(total=1.0, file=sys.stderr, leave=False, bar_format="{desc} {percentage:3.0f}%|{bar}| [{elapsed}<{remaining}]")

    def update(t, t_total):
        bar.total = t_total
        bar.n = min(t, t_total)
        bar.set_description_str(f"t = {t:.4g} of ~{t_total:.4g}", refresh=False)
        bar.refresh()

    return update, bar.close


def cmd_run(args, rest) -> int:
    method = api.get(args.method)
    mp = _method_parser(method)
    known, unknown = mp.parse_known_args(rest)
    flags = [a for a in unknown if a.startswith("-")]
    if flags:
        names = ", ".join(_flag(f.name) for f in dataclasses.fields(method.Params))
        raise InputError(f"{method.name} has no option {flags[0].split('=')[0]}; its options: {names}")
    if unknown:
        raise InputError(f"unrecognized arguments: {' '.join(unknown)}")
    params = vars(known)
    scene = Scene.named(args.scene)
    if args.t_end is not None:
        scene = scene.with_(t_end=args.t_end)
    if args.dump_format is not None and args.dump_every is None:
        raise InputError("--dump-format needs --dump-every")
    if args.dump_every is not None:
        scene = scene.with_(dump_every=args.dump_every, dump_format=args.dump_format or scene.dump_format)
    if args.checkpoint_every is not None:
        scene = scene.with_(checkpoint_every=args.checkpoint_every)
    if args.max_drift is not None:
        scene = scene.with_(max_drift=args.max_drift)
    if args.k_every is not None:
        scene = scene.with_(k_every=args.k_every)
    if args.mesh_png:
        scene = scene.with_(images=tuple(scene.images) + ("mesh",))
    pl = api.plan(method.name, args.n, scene=scene, out=args.out, resume=args.resume, **params)
    update, close = _progress_bar(not args.quiet and sys.stderr.isatty() and mpi_rank() == 0)
    try:
        record = api.execute(pl, progress=update)
    finally:
        close()
    meta = record.meta
    if mpi_rank() != 0:
        return EXIT_UNSTABLE if meta["status"] == "unstable" else EXIT_OK
    print(to_json(meta) if args.json else summary_line(meta))
    if meta.get("replaced") and not args.json:
        print(f"replaced {meta['replaced']}")
    if args.compare:
        print("\n".join(comparison_lines(meta, method.reference_key(pl.params))),
              file=sys.stderr if args.json else sys.stdout)
    if meta.get("inverted_max"):
        print(f"expansion: warning: up to {meta['inverted_max']} inverted zones, the first at "
              f"t = {meta['first_inverted_t']:.6g}", file=sys.stderr)
    if meta["status"] != "ok":
        print(f"expansion: {meta['status']}: {meta['message']}", file=sys.stderr)
    return EXIT_UNSTABLE if meta["status"] == "unstable" else EXIT_OK


def summary_line(meta: dict) -> str:
    """One line for the terminal: the scene's own figures, to a sensible precision."""
    head = f"{meta['label']} n = {meta['n']}"
    err = meta.get("exact_error") or {}
    if "K_end_rel" in err:
        fields = ", ".join(f"{k[3:]} {err[k]:.3g}" for k in ("L1_rho", "L1_u", "L1_P") if k in err)
        body = (f"L1 errors {fields or '(no fields offered)'}; K/M at t = {meta['t_end']:.4g}: {err['K_end_over_M']:.5g} "
                f"(exact {err['K_end_over_M_exact']:.5g}, {err['K_end_rel']:+.2%})")
    elif meta.get("dS_expected") is not None:
        body = (f"S/N rose by {number(meta.get('dS_tau'), '{:.4g}')} by tau and {number(meta.get('dS_2tau'), '{:.4g}')} by 2 tau "
                f"(ln 4 = {meta['dS_expected']:.4f})")
    else:
        body = (f"t_max = {number(meta.get('t_max'), '{:.5g}')}, K_max = {number(meta.get('K_max'), '{:.5g}')}, t_min = {number(meta.get('t_min'), '{:.5g}')}, "
                f"K_min = {number(meta.get('K_min'), '{:.5g}')}")
    return (f"{head}: {body}; energy drift {number(meta.get('energy_drift'), '{:.2g}')}; {meta['steps']} steps in "
            f"{meta['wall_s']:.1f} s -> {meta['out'] or '(not saved)'}")


def cmd_decks(args) -> int:
    written = resources.export(args.out)
    print(f"wrote {len(written)} files into {args.out} (lammps_inputs/, analysis/)" if written
          else f"{args.out} holds these decks and scripts already")
    return EXIT_OK


def cmd_ke_history(args) -> int:
    from expansion.analysis import ke_history   # deferred: MDAnalysis takes a second to import
    code, line = ke_history.run(args.source, args.dt, args.h, args.out, args.workers)
    if line is not None:
        print(line)
    return code


def cmd_lattice(args) -> int:
    path, N, L = decks.write_lattice(args.n, args.out)
    print(f"wrote {N} particles, L = {L:g}, to {path}")
    return EXIT_OK


def cmd_reference(args) -> int:
    if args.scene != "table1":
        print(reference_study.show_exact(args.scene, as_json=args.json))
        return EXIT_OK
    if args.show:
        print(reference_study.show(as_json=args.json))
        return EXIT_OK
    try:
        levels = tuple(int(v) for v in args.levels.split(","))
    except ValueError:
        raise InputError(f"--levels must be comma-separated integers, got {args.levels!r}") from None
    reference_study.run_reference(args.root, levels, install=args.install, stale=args.reuse_stale, partial=args.partial, scheduler=args.scheduler)
    return EXIT_OK


def cmd_bench(args) -> int:
    if args.ship:
        ship(args.root)
        return EXIT_OK
    rerun = tuple(m for m in args.rerun.split(",") if m)
    report = run_bench(args.root, part=args.part, quick=args.quick, force=args.force, report_only=args.report_only,
                       stale=args.reuse_stale, rerun=rerun, methods=_names(args.methods), scheduler=args.scheduler)
    print(f"report: {report}")
    return EXIT_OK


def _dispatch(args, rest) -> int:
    if args.command == "run":
        return cmd_run(args, rest)
    if rest:
        raise InputError(f"unrecognized arguments: {' '.join(rest)}")
    if args.command == "lattice":
        return cmd_lattice(args)
    if args.command == "decks":
        return cmd_decks(args)
    if args.command == "ke-history":
        return cmd_ke_history(args)
    if args.command == "table1":
        run_table(root=args.root, quick=args.quick, force=args.force, jobs=args.jobs, stale=args.reuse_stale,
                  extended=args.extended, paste_into=args.paste, methods=_names(args.methods),
                  scheduler=args.scheduler, mpi_ranks=args.mpi_ranks)
    elif args.command == "stress":
        if args.part == "disorder":
            run_disorder(root=args.root, full=args.full, jobs=args.jobs, stale=args.reuse_stale, scheduler=args.scheduler)
        elif args.part == "lagrange-failure":
            run_failure(root=args.root, n=args.n)
        elif args.part == "envelope":
            run_envelope(root=args.root, full=args.full, jobs=args.jobs, force=args.force, stale=args.reuse_stale, methods=_names(args.methods),
                         scheduler=args.scheduler)
        else:
            run_stress(root=args.root, part=args.part)
    elif args.command == "bench":
        return cmd_bench(args)
    elif args.command == "verify":
        print(f"report: {run_verify(root=args.root, scene=args.scene, quick=args.quick, jobs=args.jobs, force=args.force, stale=args.reuse_stale, methods=_names(args.methods), scheduler=args.scheduler)}")
    elif args.command == "figures":
        make_figures(root=args.root)
        print(f"report: {write_report(args.root)}")
    elif args.command == "methods":
        print(methods_listing())
    elif args.command == "docs":
        publish(root=args.root, docs=args.docs)
    elif args.command == "warmup":
        print(f"warmup: {warmup.warmup(jobs=args.jobs, all_variants=args.all_variants):.1f} s")
    elif args.command == "reference":
        return cmd_reference(args)
    elif args.command == "advise":
        print(advise(args.root, args.error, args.quantity, scene=args.scene))
    elif args.command == "overview":
        run_overview(progress_factory=lambda: _progress_bar(sys.stderr.isatty())[0])
    return EXIT_OK


def _interrupted(exc: BaseException) -> bool:
    """Whether ``exc`` wraps a KeyboardInterrupt (numba's dispatcher turns one raised during its call
    into "SystemError: ... returned a result with an exception set", the interrupt its cause)."""
    seen = set()
    while exc is not None and id(exc) not in seen:
        if isinstance(exc, KeyboardInterrupt):
            return True
        seen.add(id(exc))
        exc = exc.__cause__ or exc.__context__
    return False


def _sigterm(signum, frame):
    raise KeyboardInterrupt("SIGTERM")


def _warn(message, category, filename, lineno, file=None, line=None):
    kind = "note" if issubclass(category, ExpansionWarning) else "warning"
    print(f"expansion: {kind}: {message}", file=sys.stderr)


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    runtime.configure()
    previous = signal.signal(signal.SIGTERM, _sigterm)
    old_show = warnings.showwarning
    undo_log = None
    warnings.showwarning = _warn
    warnings.simplefilter("always", ExpansionWarning)
    try:
        parser = build_parser()
        if not argv:
            parser.print_help()
            return EXIT_OK
        args, rest = parser.parse_known_args(argv)
        undo_log = log.to_terminal(logging.DEBUG if getattr(args, "verbose", False) else
                                   logging.WARNING if getattr(args, "quiet", False) else logging.INFO)
        return _dispatch(args, rest)
    except InputError as exc:
        print(f"expansion: error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    except api.Interrupted as exc:
        print(f"expansion: interrupted; no result written; {exc}", file=sys.stderr)
        return EXIT_INTERRUPT
    except KeyboardInterrupt:
        print("expansion: interrupted; no result written (a checkpoint, if any, is kept for --resume)", file=sys.stderr)
        return EXIT_INTERRUPT
    except LammpsUnavailable as exc:
        print(f"expansion: error: {exc}", file=sys.stderr)
        return EXIT_INTERNAL
    except PluginError as exc:   # the plugin's own code: named, one line (the traceback on request)
        if "--traceback" in argv:
            print(exc.trace or traceback.format_exc(), file=sys.stderr, end="")
        print(f"expansion: error: {exc}" + ("" if "--traceback" in argv else "; --traceback shows where"),
              file=sys.stderr)
        return EXIT_INTERNAL
    except Exception as exc:  # a bug: one line, not a traceback
        if _interrupted(exc):   # a signal raised inside a compiled kernel's call comes back wrapped
            print("expansion: interrupted; no result written (a checkpoint, if any, is kept for --resume)",
                  file=sys.stderr)
            return EXIT_INTERRUPT
        if "--traceback" in argv:
            traceback.print_exc()
        text = str(exc).strip().splitlines()[0] if str(exc).strip() else ""
        where = traceback.extract_tb(exc.__traceback__)[-1] if exc.__traceback__ is not None else None
        at = f" (at {where.filename.rsplit('/', 1)[-1]}:{where.lineno}, in {where.name})" if where else ""
        print(f"expansion: internal error: {type(exc).__name__}: {text}{at}; please report it with the command"
              + ("" if "--traceback" in argv else "; --traceback shows the whole traceback"), file=sys.stderr)
        return EXIT_INTERNAL
    finally:
        signal.signal(signal.SIGTERM, previous)
        warnings.showwarning = old_show
        if undo_log is not None:
            undo_log()
        api.mpi_finalize()     # under mpirun: every rank ends MPI before it exits


if __name__ == "__main__":
    sys.exit(main())
