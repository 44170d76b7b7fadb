"""results/bench/BENCH.md and pareto.png from bench.csv, riemann.csv, the continuum reference and
measurements.json (the defaults' and the CFL's measurements).

Nothing here runs a method: ``expansion bench --report-only`` redraws the
report from the files a previous ``expansion bench`` wrote.
"""
from __future__ import annotations

import json
import math
import time
from pathlib import Path

import numpy as np

import expansion.plotting as plotting
from expansion.core.errors import InputError
from expansion.core.provenance import stamp

from expansion.core.record import atomic_write
from expansion.studies.bench import riemann
from expansion.core.text import number, table
from expansion.studies.bench.sweep import (EARLY, label_of, METRICS, RESOLVES, TARGETS, WINDOW, cheapest, load_reference,
                                           pareto_front, read_csv, uncertainty)

TITLES = {"err_early": f"early history error max |K/M - K_ref/M| / max K_ref/M over t/L <= {EARLY} (before the shocks)",
          "err_hist": f"history error max |K/M - K_ref/M| / max K_ref/M over t/L <= {WINDOW}",
          "err_kmax": "K_max/M error", "err_tmax": "t_max/L error", "err_kmin": "K_min/M error",
          "err_tmin": "t_min/L error"}


def extrapolated_wall(rows: list[dict], method: str, target: float, metric: str) -> dict | None:
    """Wall time at ``target`` from a power law err = a wall^b through each setting's three
    largest sizes of ``method``; the least over settings whose error falls at least as
    wall^-0.3 there (a slower fall is taken as levelling off: no estimate)."""
    best = None
    for setting in dict.fromkeys(r["setting"] for r in rows if r["method"] == method):
        pts = sorted((r for r in rows if r["method"] == method and r["setting"] == setting and r["status"] == "ok"
                      and math.isfinite(r[metric]) and r[metric] > 0), key=lambda r: r["n"])[-3:]
        if len(pts) < 3:
            continue
        b, a = np.polyfit(np.log([p["wall_s"] for p in pts]), np.log([p[metric] for p in pts]), 1)
        if b > -0.3:
            continue
        wall = float(np.exp((math.log(target) - a) / b))
        if best is None or wall < best["wall_s"]:
            best = dict(wall_s=wall, setting=setting, sizes=[p["n"] for p in pts], slope=float(b))
    return best


def _cell(r):
    return f"{r['wall_s']:.3g} s ({r['setting']}, n = {r['n']})"


def pareto_table(rows: list[dict], metric: str, ref_err: float) -> list[str]:
    """Cheapest measured run per method at each target, the winner, and the reference's own uncertainty.
    A target is ranked only where the reference's uncertainty is at most a fifth of it (RESOLVES):
    below that, a run's distance from the reference is not resolved, and the cell says so."""
    methods = list(dict.fromkeys(r["method"] for r in rows))
    resolved = {t: ref_err <= t / RESOLVES for t in TARGETS}
    lines = [["reference's uncertainty"] + [f"{ref_err:.3%} ({'<=' if resolved[t] else '>'} a fifth)" for t in TARGETS]
             + [""]]
    for m in methods:
        cells = []
        for t in TARGETS:
            if not resolved[t]:
                cells.append("not ranked")
                continue
            r = cheapest(rows, t, metric, m)
            if r is not None:
                cells.append(_cell(r))
                continue
            ex = extrapolated_wall(rows, m, t, metric)
            cells.append("not reached" + (f"; ~{ex['wall_s']:.3g} s extrapolated ({ex['setting']}, "
                                          f"err ~ wall^{ex['slope']:.2f} through n = {', '.join(map(str, ex['sizes']))})"
                                          if ex else "; no estimate (the error levels off)"))
        finite = [r for r in rows if r["method"] == m and math.isfinite(r[metric])]
        best = min(finite, key=lambda r: r[metric]) if finite else None
        lines.append([label_of(m)] + cells + [f"{best[metric]:.2%} ({best['setting']}, n = {best['n']})" if best else "-"])
    win = []
    for t in TARGETS:
        r = cheapest(rows, t, metric) if resolved[t] else None
        win.append("not ranked" if not resolved[t] else f"**{label_of(r['method'])}** {_cell(r)}" if r
                   else "none measured")
    lines.append(["winner"] + win + [""])
    md = table(["method"] + [f"{t:.1%}".replace(".0%", "%") for t in TARGETS] + ["least error measured"], lines)
    unresolved = [f"{t:.1%}" for t in TARGETS if not resolved[t]]
    if unresolved:
        md += ["", f"Not ranked at {', '.join(unresolved)}: the reference's uncertainty ({ref_err:.2%}) is more than a "
               "fifth of the target, so a run's distance from the continuum is not resolved there (the least error "
               "measured is still shown)."]
    return md


COLOURS = {"spam": "tab:red", "spam_m": "tab:orange", "euler": "tab:blue", "lagrange": "tab:green", "fv": "tab:purple"}
PLUGIN_COLOURS = ("tab:brown", "tab:pink", "tab:olive", "tab:cyan", "tab:gray", "k")   # a plugin's, in order of appearance


def plot(rows: list[dict], bands: dict, path: Path, metrics=("err_early", "err_hist", "err_kmax", "err_tmax")) -> Path:
    """pareto.png: wall time against each error metric, every setting a line, the front dashed,
    ``bands`` (metric -> the reference's uncertainty) shaded."""
    series, front = {}, {}
    plugins = [m for m in dict.fromkeys(r["method"] for r in rows) if m not in COLOURS]
    colour = dict(COLOURS, **{m: PLUGIN_COLOURS[i % len(PLUGIN_COLOURS)] for i, m in enumerate(plugins)})
    for metric in metrics:
        series[metric] = []
        for m in dict.fromkeys(r["method"] for r in rows):
            for setting in dict.fromkeys(r["setting"] for r in rows if r["method"] == m):
                pts = sorted((r for r in rows if r["method"] == m and r["setting"] == setting
                              and math.isfinite(r[metric]) and r[metric] > 0), key=lambda r: r["n"])
                if pts:
                    series[metric].append((f"{label_of(m)} {setting}", colour[m],
                                           [p[metric] for p in pts], [p["wall_s"] for p in pts]))
        f = pareto_front(rows, metric)
        front[metric] = ([p[metric] for p in f], [p["wall_s"] for p in f])
    return plotting.pareto(series, front, TARGETS, bands, path,
                           "Run time against error, sinusoidal expansion (expansion bench)")


# -- each part's section of BENCH.md, from its files alone (bench/main.py's PARTS) ----------------

def render_sweep(bench: Path, measured: dict) -> list[str]:
    csv_path = bench / "bench.csv"
    return sweep_md(bench, csv_path) if csv_path.exists() else ["Sweep: not run yet (`expansion bench --part sweep`).", ""]


def render_riemann(bench: Path, measured: dict) -> list[str]:
    path = bench / "riemann.csv"
    return riemann.front_md(riemann.read_rows(path)) if path.exists() else []


def render_defaults(bench: Path, measured: dict) -> list[str]:
    return defaults_md(measured) if "defaults" in measured else \
        ["Not measured in this folder: `--part defaults` (the particle time step's rule; docs/decisions.md records "
         "the last measurement).", ""]


def render_cfl(bench: Path, measured: dict) -> list[str]:
    return cfl_md(measured) if "cfl" in measured else \
        ["Not measured in this folder: `--part cfl` (Lagrange's CFL number by the same rule; docs/decisions.md).", ""]


def render_viscosity(bench: Path, measured: dict) -> list[str]:
    """VISCOSITY.md's table as a section of BENCH.md (a link to it would break in the published copy)."""
    page = bench / "VISCOSITY.md"
    if not page.exists():
        return []
    return [("#" + line) if line.startswith("#") else line for line in page.read_text().splitlines()] + [""]


def write_report(root, renders) -> Path:
    """BENCH.md (and pareto.png) from whatever parts have been measured (``renders``: each part's
    render(bench folder, measurements.json's data), in order); an InputError if none has."""
    bench = Path(root) / "bench"
    sp_path = bench / "measurements.json"
    if not any(p.exists() for p in (bench / "bench.csv", sp_path, bench / "VISCOSITY.md", bench / "riemann.csv")):
        raise InputError(f"{bench / 'bench.csv'} is missing: run `expansion bench` first")
    measured_parts = json.loads(sp_path.read_text()) if sp_path.exists() else {}
    md = ["# Run time against error", "", stamp("expansion bench") + " (each part's own measurements name their "
          "commits below.)", ""]
    for render in renders:
        md += render(bench, measured_parts)
    md += ["The developers' timings (a step against plain `lmp`, the kernels, the trajectory, the cluster) are "
           "the timing suite's, outside the package: `benchmarks/`, `make benchmarks`, docs/performance.md.", ""]
    atomic_write(bench / "BENCH.md", lambda f: f.write("\n".join(md) + "\n"))
    return bench / "BENCH.md"


SHIFTS = ("t_max shift", "K_max shift", "t_min shift", "K_min shift")


def _shift_cells(row: dict) -> list[str]:
    """The four extrema's shifts of a defaults row, as table cells."""
    return [number(row[f"err_{k}"], "{:.1e}") for k in ("t_max", "K_max", "t_min", "K_min")]


def defaults_md(speed: dict) -> list[str]:
    """The particle time step and cadence table (``--part defaults``) and the rule's verdict."""
    rows, chosen = speed["defaults"], speed.get("defaults_chosen", {})
    md = ["## The particle time step and sampling cadence", "",
          "Each extremum's shift from the dt = 0.05, tau/200 run against what the rule allows: a tenth of its "
          "resolution error (its distance from the continuum) or the chaos floor (the largest shift any of three "
          "random 1e-9 nudges of the lattice causes), whichever is larger. 'worst' is the largest shift/allowed over the four extrema: the rule "
          "holds at 1 or below.", "",
          ]
    md += table(["method", "n", "dt", "cadence", "steps", "wall s", "energy drift", *SHIFTS, "worst"],
                [[r["method"], r["n"], r["dt"], r["cadence"], r["steps"], f"{r['wall_s']:.1f}", f"{r['drift']:.2g}",
                  *_shift_cells(r), f"{r['worst_ratio']:.2f}"] for r in rows])
    md += ["", "Largest dt meeting the rule at every size at tau/200: " + ", ".join(f"{m} {v}" for m, v in chosen.items())
           + ".", ""]
    return md


def cfl_md(speed: dict) -> list[str]:
    """Lagrange's CFL number (``--part cfl``): the same rule as the particle time step."""
    rows = speed["cfl"]
    md = ["## Lagrange's CFL number", "",
          "Each extremum's shift from the smallest cfl's run against a tenth of that run's distance from the "
          "continuum; 'worst' is the largest ratio over the four extrema (the rule holds at 1 or below; a run "
          "that failed is inf).", "",
          ]
    md += table(["n", "cfl", "steps", "wall s", "status", *SHIFTS, "worst", "worst aspect", "inverted"],
                [[r["n"], r["cfl"], r["steps"], f"{r['wall_s']:.1f}", r["status"], *_shift_cells(r),
                  number(r["worst_ratio"], "{:.3g}") if r["status"] == "ok" else "inf", number(r.get("aspect"), "{:.3g}"),
                  number(r.get("inverted"), "{}")] for r in rows])
    md += ["", f"Largest cfl meeting the rule at every size, with the next larger one still running: "
           f"{speed.get('cfl_chosen')}.", ""]
    return md


def measured(speed: dict, key: str) -> str:
    """What measured a part of measurements.json: its command, commit and date (blank line if unknown)."""
    m = (speed.get("measured") or {}).get(key)
    if not m:
        return "Measured before measurements.json recorded its commits."
    dirty = " with uncommitted changes" if m.get("dirty") else ""
    return f"Measured by `{m.get('command')}` at commit {m.get('commit')}{dirty}, {m.get('date')}."


def sweep_md(bench: Path, csv_path: Path) -> list[str]:
    rows = read_csv(csv_path)
    if not rows:
        raise InputError(f"{csv_path} holds no points")
    ref = load_reference()
    bands = {m: uncertainty(ref, m) for m in METRICS}
    levels = ", ".join(map(str, ref["levels"]))
    plot(rows, bands, bench / "pareto.png", metrics=("err_early", "err_hist", "err_kmax", "err_tmax"))
    first = rows[0]
    loads = [r["load1_at_start"] for r in rows if math.isfinite(r["load1_at_start"])]
    commits = sorted({(r.get("commit") or "-")[:7] for r in rows})
    md = [f"Generated by `expansion bench` ({time.strftime('%Y-%m-%d %H:%M')}; the points ran at commit "
          f"{', '.join(commits)}). Machine: {first['cpu']}, "
          f"{first['cores']} cores. Versions: expansion {first['expansion']}, LAMMPS {first['lammps']}, pyro "
          f"{first['pyro'] or next((r['pyro'] for r in rows if r['pyro']), '-')}, NumPy {first['numpy']}, numba "
          f"{first['numba']}, Python {first['python']}. Points ran one at a time"
          + (f"; load average at their start {min(loads):.2f} to {max(loads):.2f}." if loads else "."), "",
          "## The reference", "",
          f"The inviscid continuum (docs/physics.md 7) from `expansion reference`: {ref['scheme']} on levels "
          f"{levels} (an extremum also from finer levels still running, where their history covers it: the table "
          "names the levels), Richardson-extrapolated with the observed order; it does not come "
          "from the methods it measures. Its own uncertainty (the spread of the extrapolations):", ""]
    lines = [[f"history K/M(t/L), t/L <= {WINDOW}", "-", f"{ref['history_err']:.3%} of max K/M",
              ", ".join(map(str, ref.get("history_sizes", ref["levels"])))],
             [f"early history, t/L <= {EARLY}", "-", f"{ref['early_err']:.3%} of max K/M",
              ", ".join(map(str, ref.get("early_sizes", ref["levels"])))]]
    for metric, key in (("err_tmax", "t_max_L"), ("err_kmax", "K_max_M"), ("err_tmin", "t_min_L"), ("err_kmin", "K_min_M")):
        lines.append([key, f"{ref['extrema'][key]:.6g}", f"{bands[metric]:.3%}",
                      ", ".join(map(str, ref.get("sizes", {}).get(key, ref["levels"])))])
    md += table(["quantity", "reference", "its uncertainty", "levels"], lines)
    md += ["", "Errors: " + "; ".join(f"`{k}`: {v}" for k, v in TITLES.items()) + ". Wall time: the whole "
           "`expansion.run` call (start-up, numba and LAMMPS set-up included) of the `bench` scene, which records K "
           "alone to t/L = 0.95.", "", "![Pareto](pareto.png)", ""]
    for metric in METRICS:
        md += [f"## Cheapest run at each target: {TITLES[metric]}", "",
               "Measured points only; where no point reaches a target, the estimate from the power-law fit "
               "is marked as such.", ""]
        md += pareto_table(rows, metric, bands[metric])
        md.append("")
    md += ["## Every point", ""]
    pct = lambda v: "-" if not math.isfinite(v) else f"{v:.2%}"   # noqa: E731
    md += table(["method", "setting", "n", "steps", "wall s", "early", "history", "K_max", "t_max", "K_min", "t_min",
                 "status", "reused"],
                [[label_of(r["method"]), r["setting"], r["n"], r["steps"], f"{r['wall_s']:.3g}",
                  *(pct(r[k]) for k in ("err_early", "err_hist", "err_kmax", "err_tmax", "err_kmin", "err_tmin")),
                  r["status"], "yes" if r["reused"] else "no"] for r in rows])
    return md + [""]
