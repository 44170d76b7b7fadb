"""Table I: every row of the paper's table (and the larger sizes), the continuum-limit extrapolation.

Rows: SPAM and SPAM_M at N = 32^2 ... 256^2; Euler(0.05), Euler(0.10), Lagrange and fv at
V = 12^2 ... 192^2 (docs/physics.md 5), all on the Table I scene with default settings, in their default
folders (:func:`expansion.api.default_out`), so ``make run`` and the bench reuse them. A finished
row is reused when its parameters, scene and code match (``force`` reruns; ``stale`` reuses rows
of other code too).

Extrapolation (docs/physics.md 5): per method, K_max/M and t_max/L against 1/L, by the form (see convergence.FORMS:
docs/physics.md's linear fit over the three largest sizes, a quadratic, or a power law of the observed
order) that best predicts the largest size from the smaller ones; the intercept is the continuum
value, its uncertainty the larger of the fit's standard error and the spread to the next-best
form, and it is set beside the continuum reference. M is the total mass, so particles and grids
compare.
"""
from __future__ import annotations

import json
import logging
import math
import time
from pathlib import Path

import numpy as np

import expansion.api as api
from expansion.core import convergence, pool, provenance, reference
from expansion.core.errors import InputError
from expansion.core.text import number, plus_minus, table
from expansion.core.record import atomic_write, write_csv
from expansion.core.reference import KEYS, paper_row
from expansion.core.scene import Scene

log = logging.getLogger(__name__)

PARTICLE_SIZES = (32, 64, 128, 256)
GRID_SIZES = (12, 24, 48, 96, 192)
EXTENDED = {"particles": (512,), "grid": (384,)}   # ``--extended``: beyond the paper's sizes
MPI_RANKS = pool.MPI_RANKS   # an extended particle row runs on this many MPI ranks (LAMMPS's own MPI), one thread each
QUICK = {"particles": 64, "grid": 48}


def rows(quick: bool = False, extended: bool = False, methods: tuple = (), mpi_ranks: int | None = None) -> list[dict]:
    """Every row: label, method, n, params, the paper's key, and its folder name under root;
    ``extended`` adds EXTENDED's sizes (particle rows there on MPI_RANKS ranks: ``mpi``, the ranks);
    ``methods``: only these methods' rows, a plugin's (its label, its defaults) among them;
    ``mpi_ranks``: every particle row on that many ranks (1: none on several)."""
    if mpi_ranks is not None and (isinstance(mpi_ranks, bool) or not isinstance(mpi_ranks, int) or mpi_ranks < 1):
        raise InputError(f"--mpi-ranks must be a whole number >= 1, got {mpi_ranks!r}")
    out = []
    for label, method, params in api.series(methods):
        layout = api.layout(method)
        sizes = (PARTICLE_SIZES if layout == "particles" else GRID_SIZES) + (EXTENDED[layout] if extended else ())
        for n in sizes:
            if quick and n > QUICK[layout]:
                continue
            out.append(dict(label=label, method=method, n=n, params=params, layout=layout, weight=api.weight(method),
                            key=api.reference_key(method, **params),
                            mpi=_ranks(layout, n, mpi_ranks)))
    return out


def _ranks(layout: str, n: int, asked: int | None) -> int:
    """The MPI ranks a row runs on; 0: in this process (a particle row asked for one rank, or a grid row)."""
    if layout != "particles":
        return 0
    ranks = asked if asked is not None else (MPI_RANKS if n in EXTENDED[layout] else 1)
    return ranks if ranks > 1 else 0


def folder(root: Path, row: dict) -> Path:
    return api.default_out(row["method"], row["n"], Scene.table1(), root, **row["params"])


def _run_row(row: dict, root: str, threads: int | None = None) -> dict:
    """One row in its Table I folder (a worker process runs this); ``threads`` (particle rows) overrides
    the default threads, which only decide how the run executes, not its folder or its physics. An
    ``mpi`` row runs as ``mpiexec -np RANKS expansion run ...`` with one thread per rank (one rank
    and two give the same numbers: tests); its summary is read back from the folder."""
    out = folder(Path(root), row)
    if row.get("mpi"):
        return pool.run_on_ranks(row, out)
    extra = api.threads(row["method"], threads)
    return api.run(row["method"], row["n"], out=out, **row["params"], **extra).meta


def _read_row(row: dict, out: Path) -> dict:
    """A finished row's summary, from its folder (a row a cluster ran)."""
    return json.loads((out / "summary.json").read_text())


ROWS = pool.Rows(run=_run_row, folder=folder, read=_read_row)


def run_table(root: str = "results", quick: bool = False, force: bool = False, jobs: int = 2, stale: bool = False,
              extended: bool = False, paste_into: str | None = None, methods: tuple = (),
              scheduler: str | None = None, mpi_ranks: int | None = None) -> list[dict]:
    """Run (or reuse) the rows, write table1.md and table1.csv; return the rows with results.
    ``scheduler``: a Dask scheduler's address (or ``local``) to run the rows on
    (:func:`expansion.core.pool.run_rows`); ``mpi_ranks``: every particle row on that many MPI ranks."""
    root_p = Path(root)
    if paste_into is not None:
        _pasteable(Path(paste_into))   # before any work
    todo = rows(quick, extended, methods, mpi_ranks)
    start = time.perf_counter()
    done = []

    def report(row, meta, reused=False):
        row["meta"] = meta
        done.append(row)
        tag = "reused" if reused else f"{number(meta['wall_s'], '{:.1f}')} s"
        ext = ", ".join(f"{k} {meta[k]:.4g}" if meta.get(k) is not None else f"{k} -" for k in KEYS)
        log.info(f"[{len(done)}/{len(todo)}] {row['label']} n = {row['n']}: {ext}  ({tag}, {meta['status']})")

    pending = pool.unfinished(todo, lambda r: None if force else api.finished(
        folder(root_p, r), r["method"], Scene.table1(), stale=stale, statuses=("ok", "unstable"), **r["params"]),
        lambda r, rec: report(r, rec.meta, True))
    failures = pool.run_rows(pending, ROWS, root, report, jobs=max(1, jobs), scheduler=scheduler,
                             failed=lambda row, exc: report(row, pool.failed_meta(row, exc)))
    pool.in_order(done, todo)
    wall = time.perf_counter() - start
    where = f"--scheduler {scheduler}" if scheduler else f"--jobs {jobs}"
    write_outputs(done, root_p, wall, quick, where=where, extended=extended)
    log.info(f"wrote {root_p / 'table1.md'} and {root_p / 'table1.csv'} ({wall:.0f} s, {where})")
    if paste_into is not None:
        paste(done, Path(paste_into), command_line(quick, extended))
    pool.raise_failures(failures, len(todo))
    return done


# -- the table and the extrapolation -------------------------------------------------

def extrapolate(done: list[dict]) -> list[dict]:
    """Per method: K_max/M and t_max/L linear in 1/L over the three largest sizes; (value, error, slope)."""
    out = []
    for label in dict.fromkeys(r["label"] for r in done):
        pts = _points(done, label)[-3:]
        if len(pts) < 2:
            continue
        x = np.array([1.0 / m["L"] for m in pts])
        res = dict(label=label, sizes=[m["n"] for m in pts], converges=_converges(done, label))
        for name, y in (("K_max/M", [m["K_max"] / m["M"] for m in pts]), ("t_max/L", [m["t_max"] / m["L"] for m in pts])):
            res[name] = convergence.linear_fit(x, np.array(y))
        out.append(res)
    return out


def _points(done, label):
    return sorted((r["meta"] for r in done if r["label"] == label and r["meta"].get("K_max") is not None
                   and r["meta"].get("max_confirmed")), key=lambda m: m["L"])


# -- the continuum limit, with the form of the extrapolation chosen by measurement ----------------

def continuum_limit(pts: list[dict], key: str) -> dict:
    """The limit of ``key`` (K_max/M or t_max/L) over a method's sizes (:func:`convergence.limit`:
    the asymptotic range only, the best-predicting form, no limit claimed where the sequence turns)."""
    x = [1.0 / m["L"] for m in pts]
    y = [m["K_max"] / m["M"] if key == "K_max/M" else m["t_max"] / m["L"] for m in pts]
    return convergence.limit(x, y, [m["n"] for m in pts])


def limits(done: list[dict]) -> list[dict]:
    """Each method's continuum limits of K_max/M and t_max/L (``continuum_limit``), with the sizes."""
    out = []
    for label in dict.fromkeys(r["label"] for r in done):
        pts = _points(done, label)
        if len(pts) >= 3:
            out.append(dict(label=label, sizes=[m["n"] for m in pts], K=continuum_limit(pts, "K_max/M"),
                            t=continuum_limit(pts, "t_max/L"), converges=_converges(done, label)))
    return out


def _converges(done, label) -> bool:
    """Whether the method of ``label``'s rows converges to the inviscid continuum (docs/physics.md 7)."""
    return api.converges(next(r["method"] for r in done if r["label"] == label))


def limit_lines(done: list[dict]) -> list[str]:
    """The markdown of the continuum section: the reference row, each method's limit against it."""
    ref = reference.continuum_extrema()
    md = ["## Continuum limit", ""]
    if ref:
        e = {k: ref[k] for k in ("t_max_L", "K_max_M", "t_min_L", "K_min_M")}
        md += ["The continuum (`expansion reference`: fv, Richardson-extrapolated; +- its uncertainty): "
               + ", ".join(f"{k.replace('_L', '/L').replace('_M', '/M')} = {plus_minus(v['value'], v['err'])}"
                           for k, v in e.items() if v.get("value") is not None) + ".", ""]
    md += ["Each method's limit of K_max/M and t_max/L in 1/L, fitted only on the sizes in the asymptotic range "
           "(the largest sizes over which the successive changes keep one sign and shrink; fewer than three, and "
           "no limit is claimed), by the form (linear over the three largest sizes, quadratic over four, or "
           "a + b L^-p through three) that best predicts the largest size from the smaller ones; +- the fit's "
           "standard error and the form's own error (the larger of the spread to the next-best form and the best "
           "form's miss in predicting the largest size from the smaller ones: an out-of-sample error) in quadrature. "
           "'off by' is the distance from the reference in units of the combined uncertainty (the limit's and the "
           "reference's in quadrature); 'within 2 sigma' says whether a method that converges to the continuum "
           "(all but conventional SPAM, docs/physics.md 7) agrees with it.", "",
           ]
    rows = []
    for lim in limits(done):
        cells = []
        for key, rk in (("K", "K_max_M"), ("t", "t_max_L")):
            c = lim[key]
            r = ref.get(rk) if ref else None
            cells.append(", ".join(map(str, c["sizes"])))
            if c["value"] is None:
                cells += ["-", c["why"], "-", "-", "-"]
                continue
            if r and r.get("value") is not None:
                d = (c["value"] - r["value"]) / r["value"]
                sigma = abs(c["value"] - r["value"]) / math.hypot(c["err"], r["err"] or 0.0)
                agrees = ("yes" if sigma <= 2 else "no") if lim["converges"] else "(not expected to)"
                cells += [c["form"], plus_minus(c["value"], c["err"]), f"{d:+.2%}", f"{sigma:.1f} sigma", agrees]
            else:
                cells += [c["form"], plus_minus(c["value"], c["err"]), "-", "-", "-"]
        rows.append([lim["label"]] + cells)
    side = ["sizes fitted", "form", "{} limit", "vs continuum", "off by", "within 2 sigma"]
    md += table(["method"] + [c.format("K_max/M") for c in side] + [c.format("t_max/L") for c in side], rows)
    md += ["", "Prediction residuals of each form (its fit without the largest size, minus the largest size's value):", ""]
    md += table(["method", "quantity"] + list(convergence.FORMS),
                [[lim["label"], name] + [number(lim[key]["forms"].get(k, {}).get("residual"), "{:+.2e}")
                                         for k in convergence.FORMS]
                 for lim in limits(done) for key, name in (("K", "K_max/M"), ("t", "t_max/L"))])
    return md


def table_rows(done: list[dict]) -> list[dict]:
    table = []
    for r in done:
        m, ref = r["meta"], paper_row(r["key"], r["n"])
        setting = f" (rezone {m['rezone']})" if m.get("rezone") else ""   # which Lagrange made the row: ALE or pure
        row = dict(method=r["label"] + setting, size=f"{r['n']}^2", n=r["n"], status=m["status"], wall_s=m["wall_s"])
        for k in KEYS:
            row[k] = m.get(k)
            row[f"paper_{k}"] = ref[k] if ref else None
            row[f"diff_{k}"] = (m[k] - ref[k]) / ref[k] if ref and m.get(k) is not None else None
        table.append(row)
    return table


def lagrange_clock(done: list[dict]) -> list[str]:
    """Whether our Lagrange runs on the Euler clock or the paper's early one, computed at each size
    where both exist: |t - t_Euler(0.05)| against |t - t_paper Lagrange|, for t_max and t_min."""
    ours = {r["n"]: r["meta"] for r in done if r["label"] == "Lagrange"}
    eul = {r["n"]: r["meta"] for r in done if r["label"] == "Euler(0.05)"}
    lines, verdicts = [], []
    for n in sorted(set(ours) & set(eul)):
        paper = paper_row("lagrange", n)
        for k in ("t_max", "t_min"):
            a, b = ours[n].get(k), eul[n].get(k)
            if a is None or b is None:
                continue
            d_e = (a - b) / b
            text = f"V = {n}^2, {k}: ours {a:.4g}, Euler(0.05) {b:.4g} ({d_e:+.1%})"
            if paper:
                d_p = (a - paper[k]) / paper[k]
                text += f", paper's Lagrange {paper[k]:.4g} ({d_p:+.1%})"
                verdicts.append(abs(d_e) < abs(d_p))
            lines.append(f"- {text}")
    if verdicts:
        closer = sum(verdicts)
        lines.append(f"- Ours is nearer Euler's time than the paper's Lagrange time in {closer} of {len(verdicts)} "
                     "comparisons" + (": it runs on the Euler clock." if closer == len(verdicts) else "."))
    return lines


def write_outputs(done: list[dict], root: Path, wall: float, quick: bool, where: str = "--jobs 1",
                  extended: bool = False) -> None:
    root.mkdir(parents=True, exist_ok=True)
    rows = table_rows(done)
    write_csv(root / "table1.csv", rows)
    kind = " (quick rows)" if quick else " (extended: grids to 384^2, particles to 512^2)" if extended else ""
    md = [f"# Table I{kind}: first maximum and minimum of the hydrodynamic kinetic energy",
          "", "Ours beside the paper's value (Hoover, Posch, Castillo, Hoover 2000) where docs/physics.md gives one, "
          f"and the relative difference. {provenance.stamp(command_line(quick, extended))}", ""]
    lines = []
    for t in rows:
        cells = []
        for k in KEYS:
            d = t[f"diff_{k}"]
            cells += [number(t[k]) + (f" ({d:+.1%})" if d is not None else ""), number(t[f"paper_{k}"])]
        lines.append([t["method"], t["size"]] + cells + [number(t["wall_s"], "{:.1f}"), t["status"]])
    md += table(["method", "size", "t_max", "paper", "K_max", "paper", "t_min", "paper", "K_min", "paper", "wall s", "status"],
                lines)
    clock = lagrange_clock(done)
    if clock:
        md += ["", "The paper's Lagrange times sit about a quarter earlier than its Euler and SPAM_M times (docs/physics.md 5). "
               "Ours, computed from the rows above:", ""] + clock
    md += [""] + limit_lines(done)
    ex = extrapolate(done)
    for subset, name in ((ex, "all methods"), ([e for e in ex if e["converges"]], "the converging methods")):
        if len(subset) > 1:
            ks = [e["K_max/M"][0] for e in subset]
            ts = [e["t_max/L"][0] for e in subset]
            md += ["", f"Spread of the linear limits (three largest sizes), {name}: K_max/M {min(ks):.4f} to {max(ks):.4f} "
                   f"({(max(ks) - min(ks)) / np.mean(ks):.1%}), t_max/L {min(ts):.4f} to {max(ts):.4f} "
                   f"({(max(ts) - min(ts)) / np.mean(ts):.1%})."]
    md += ["", f"Total wall time of this invocation: {wall:.0f} s with {where} (reused rows count nothing)."]
    atomic_write(root / "table1.md", lambda f: f.write("\n".join(md) + "\n"))


# -- the README's results table ----------------------------------------------------------------

BEGIN, END = "<!-- table1:begin (expansion table1 --paste README.md) -->", "<!-- table1:end -->"


def summary_lines(done: list[dict]) -> list[str]:
    """The compact results table: per method, the paper's largest size (ours beside the paper's
    value) and our largest size, in the flow's units (t/L, K/M), and each method's continuum limit
    beside the reference's."""
    ref = reference.continuum_extrema() or {}
    lims = {lim["label"]: lim for lim in limits(done)}
    rows = []
    for label in dict.fromkeys(r["label"] for r in done):
        mine = sorted((r for r in done if r["label"] == label and r["meta"].get("status") == "ok"), key=lambda r: r["n"])
        papered = [r for r in mine if paper_row(r["key"], r["n"])]
        for r in ([papered[-1]] if papered else []) + ([mine[-1]] if mine and (not papered or mine[-1] is not papered[-1]) else []):
            m, p = r["meta"], paper_row(r["key"], r["n"])
            vals = [m.get("t_max"), m.get("K_max"), m.get("t_min"), m.get("K_min")]
            scaled = [v / (m["L"] if i % 2 == 0 else m["M"]) if v is not None else None for i, v in enumerate(vals)]
            vs = ", ".join(f"{(v - p[k]) / p[k]:+.1%}" if v is not None else "-" for v, k in zip(vals, KEYS)) if p else "-"
            rows.append([label, f"{r['n']}^2"] + [number(v) for v in scaled] + [vs])
        lim = lims.get(label)
        if lim:
            cells = [plus_minus(lim["t"]["value"], lim["t"]["err"]) if lim["t"]["value"] is not None else lim["t"]["why"],
                     plus_minus(lim["K"]["value"], lim["K"]["err"]) if lim["K"]["value"] is not None else lim["K"]["why"]]
            rows.append([label, "limit 1/L -> 0", cells[0], cells[1], "", "", ""])
    if ref:
        e = [ref.get(k, {}).get("value") for k in ("t_max_L", "K_max_M", "t_min_L", "K_min_M")]
        rows.append(["continuum (`expansion reference`)", ""] + [number(v) for v in e] + [""])
    return table(["method", "size", "t_max/L", "K_max/M", "t_min/L", "K_min/M",
                  "vs the paper (t_max, K_max, t_min, K_min)"], rows)


def command_line(quick: bool = False, extended: bool = False) -> str:
    """The command that makes this set of rows (the stamp of the page and of the pasted table)."""
    return "expansion table1" + (" --quick" if quick else "") + (" --extended" if extended else "")


def _pasteable(target: Path) -> str:
    """The text of ``target`` if it has the two markers in order; InputError otherwise."""
    try:
        text = Path(target).read_text()
    except OSError as exc:
        raise InputError(f"cannot read {target}: {exc}") from None
    if BEGIN not in text or END not in text or text.index(BEGIN) > text.index(END):
        raise InputError(f"{target} has no '{BEGIN}' ... '{END}' section to paste the results into")
    return text


def paste(done: list[dict], target: Path, command: str = "expansion table1") -> Path:
    """Replace the text between BEGIN and END in ``target`` (a README) by :func:`summary_lines`;
    refuses a file without both markers (nothing else of it is touched)."""
    target = Path(target)
    text = _pasteable(target)
    head, rest = text.split(BEGIN, 1)
    _, tail = rest.split(END, 1)
    body = "\n".join([BEGIN, provenance.stamp(command), "", *summary_lines(done), END])
    path = atomic_write(target, lambda f: f.write(head + body + tail))
    log.info(f"pasted the results table into {target}")
    return path
