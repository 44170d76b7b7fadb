"""results/bench/BENCH.md and pareto.png from bench.csv, the continuum reference and throughput.json.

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

from expansion.core.record import atomic_write
from expansion.studies.bench import riemann
from expansion.studies.bench.speed import pair_text
from expansion.core.text import number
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
    head = "| method | " + " | ".join(f"{t:.1%}".replace(".0%", "%") for t in TARGETS) + " | least error measured |"
    resolved = {t: ref_err <= t / RESOLVES for t in TARGETS}
    md = [head, "|---" * (len(TARGETS) + 2) + "|",
          "| reference's uncertainty | " + " | ".join(f"{ref_err:.3%} ({'<=' if resolved[t] else '>'} a fifth)"
                                                    for t in TARGETS) + " | |"]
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
        md.append(f"| {label_of(m)} | " + " | ".join(cells) + " | "
                  + (f"{best[metric]:.2%} ({best['setting']}, n = {best['n']}) |" if best else "- |"))
    win = []
    for t in TARGETS:
        r = cheapest(rows, t, metric) if resolved[t] else None
        win.append("not ranked" if not resolved[t] else f"**{label_of(r['method'])}** {_cell(r)}" if r
                   else "none measured")
    md.append("| winner | " + " | ".join(win) + " | |")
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


def _rate(v):
    return f"{v:.3g}"


def throughput_md(tp: dict) -> list[str]:
    md = ["## Throughput against baselines in the same run", "",
          f"Measured in {tp['wall_s']:.0f} s, each figure the best of {tp.get('repeat', 1)} repeats (grid loops {max(1, tp.get('repeat', 1) - 1)}); LAMMPS with 2 OpenMP threads (table pair style), numba "
          f"{tp['numba_threads']} threads, NumPy one thread; load average {tp['load1_at_end']:.2f} at the end.", "",
          "### Particles: atom-steps per second (from t = 0, 400 steps of dt = 0.05)", "",
          "| n | N | lmp binary | its Pair share | Python module, one run | numba 1 thread | numba 2 threads "
          "| SPAM run | SPAM_M run | SPAM_M fix share | lmp / SPAM | best / SPAM | best / SPAM_M |",
          "|---" * 13 + "|"]
    for r in tp["particles"]:
        md.append(f"| {r['n']} | {r['N']} | {_rate(r['lmp_atom_steps_per_s'])} | {r['lmp_pair_share']:.0%} | "
                  f"{_rate(r['library_atom_steps_per_s'])} | {_rate(r['numba_1thread_atom_steps_per_s'])} | "
                  f"{_rate(r['numba_2threads_atom_steps_per_s'])} | {_rate(r['spam_atom_steps_per_s'])} | "
                  f"{_rate(r['spam_m_atom_steps_per_s'])} | {r['spam_m_fix_share']:.0%} | {r['spam_vs_lmp']:.2f} | "
                  f"{r['spam_vs_best']:.2f} ({r['best_baseline']}) | {r['spam_m_vs_best']:.2f} |")
    md += ["", "SPAM_M's time inside the fix per step (ms):", "",
           "| n | " + " | ".join(tp["particles"][0]["spam_m_split"]) + " | whole step |",
           "|---" * (len(tp["particles"][0]["spam_m_split"]) + 2) + "|"]
    for r in tp["particles"]:
        k = r["steps"]
        md.append(f"| {r['n']} | " + " | ".join(f"{1e3 * v / k:.2f}" for v in r["spam_m_split"].values())
                  + f" | {1e3 * r['spam_m_loop_s'] / k:.2f} |")
    md += ["", "### Grids: cell-steps per second (a quarter tau of the Table I problem)", "",
           "Whole loop with the compiled kernels (the default) and with their NumPy forms; the kernels alone "
           "(evaluations x the time of one call) are the baseline.", "",
           "| method | n | steps | evaluations | NumPy loop | compiled loop | kernels alone | compiled / NumPy "
           "| kernels' share | loop / kernels | one evaluation, NumPy / compiled ms |", "|---" * 11 + "|"]
    for r in tp["grids"]:
        md.append(f"| {r['method']} | {r['n']} | {r['steps']} | {r['evaluations']} | {_rate(r['numpy_cell_steps_per_s'])} | "
                  f"{_rate(r['cell_steps_per_s'])} | {_rate(r['kernel_cell_steps_per_s'])} | "
                  f"{r['speedup_vs_numpy']:.1f}x | {r['kernel_share']:.0%} | {r['ratio']:.2f} | "
                  f"{r['numpy_eval_ms']:.3g} / {r['eval_ms']:.3g} |")
    if tp.get("fv"):
        md += ["", "### fv (pyro-hydro) against Euler(0.05), the same n, the same run", "",
               "Whole loop to a quarter tau of the Table I scene. Cell-steps per second compare the work per "
               "step; each method takes its own steps (fv's CFL 0.8, Euler's RK4 limit with RKL2 for the "
               "viscous terms, both shortened to land on the sample times), so the wall time per unit of "
               "simulated time is the cost a run sees.", "",
               "| n | fv steps | fv cell-steps/s | with pyro's own tracing | Euler steps | Euler cell-steps/s | "
               "fv / Euler, cell-steps/s | fv / Euler, wall per unit time | compiled tracing speed-up |",
               "|---" * 9 + "|"]
        md += [f"| {r['n']} | {r['fv_steps']} | {_rate(r['fv_cell_steps_per_s'])} | {_rate(r['fv_pyro_cell_steps_per_s'])} | "
               f"{r['euler_steps']} | {_rate(r['euler_cell_steps_per_s'])} | {r['fv_over_euler_rate']:.2f} | "
               f"{r['fv_over_euler_time']:.2f} | {r['tracing_speedup']:.1f}x |" for r in tp["fv"]]
    md += ["", "### More than 2x from the best baseline", ""] + gaps(tp)
    md += ["", "### Where the time goes (cProfile, own time; the largest grid, the largest particle size)", ""]
    for name, rows in tp["profiles"].items():
        md += [f"{name}:", "", "| function | calls | own s | share |", "|---|---|---|---|"]
        md += [f"| `{r['function']}` | {r['calls']} | {r['own_s']:.3f} | {r['share']:.0%} |" for r in rows]
        md.append("")
    return md


def gaps(tp: dict) -> list[str]:
    """One line per case where the project is more than 2x from its best baseline: where the time goes."""
    out = []
    for r in tp["particles"]:
        k = r["steps"]
        split = r["spam_m_split"]
        if r["spam_vs_best"] > 2:
            out.append(f"- SPAM at n = {r['n']}: {r['spam_vs_best']:.1f}x from {r['best_baseline']}. The Python "
                       f"module alone runs at {r['library_atom_steps_per_s'] / r['lmp_atom_steps_per_s']:.2f} of lmp's "
                       "rate, so the gap is the samples (the hydrodynamic K every tau/200); fewer samples close it.")
        if r["spam_m_vs_best"] > 2:
            out.append(
                f"- SPAM_M at n = {r['n']}: {r['spam_m_vs_best']:.1f}x from {r['best_baseline']}. "
                f"{r['spam_m_fix_share']:.0%} of its step is the Python fix: per step {1e3 * split['density'] / k:.2f} ms "
                f"density pass, {1e3 * split['rates'] / k:.2f} ms rates pass (forces, viscosity, XSPH, de/dt), "
                f"{1e3 * split['moves'] / k:.2f} ms moving arrays between LAMMPS and NumPy, {1e3 * split['list'] / k:.2f} ms "
                "neighbour lists. It does two pair passes where SPAM does one, each with more arithmetic per pair, "
                "so about 2x is inherent; the rest would close by doing the passes in C++ inside LAMMPS (a pair style "
                "with Monaghan's viscosity and an XSPH fix, which the SPH package does not have) or by fusing the two "
                "passes over a cell-sorted particle order in the numba code.")
    for r in tp["grids"]:
        if r["ratio"] > 2:
            out.append(f"- {r['method']} at n = {r['n']}: its loop takes {r['ratio']:.1f}x the kernels alone; the "
                       "rest is NumPy work between kernel calls (see the profile below).")
    return out or ["None: every figure is within 2x of its best baseline."]


def write_report(root="results") -> Path:
    """BENCH.md (and pareto.png) from whatever parts have been measured; an error if none has."""
    bench = Path(root) / "bench"
    csv_path, tp_path, sp_path = bench / "bench.csv", bench / "throughput.json", bench / "speed.json"
    visc = bench / "VISCOSITY.md"
    if not any(p.exists() for p in (csv_path, tp_path, sp_path, visc, bench / "riemann.csv")):
        raise InputError(f"{csv_path} is missing: run `expansion bench` first")
    md = ["# Benchmarks: run time against error, and throughput", ""]
    md += sweep_md(bench, csv_path) if csv_path.exists() else ["Sweep: not run yet (`expansion bench --part sweep`).", ""]
    if (bench / "riemann.csv").exists():
        md += riemann.front_md(riemann.read_rows(bench / "riemann.csv"))
    speed = json.loads(sp_path.read_text()) if sp_path.exists() else {}
    if "defaults" in speed:
        md += defaults_md(speed)
    if "cfl" in speed:
        md += cfl_md(speed)
    md += throughput_md(json.loads(tp_path.read_text())) if tp_path.exists() else \
        ["Throughput: not measured yet (`expansion bench --part throughput`).", ""]
    md += speed_md(speed)
    if visc.exists():
        md += ["", "Lagrange's viscosity settings: [VISCOSITY.md](VISCOSITY.md)."]
    atomic_write(bench / "BENCH.md", lambda f: f.write("\n".join(md) + "\n"))
    return bench / "BENCH.md"


def _shift_cells(row: dict) -> str:
    """The four extrema's shifts of a defaults row, as table cells."""
    return " | ".join(number(row[f"err_{k}"], "{:.1e}") for k in ("t_max", "K_max", "t_min", "K_min"))


def defaults_md(speed: dict) -> list[str]:
    """The particle time step and cadence table (``--part defaults``) and the rule's verdict."""
    rows, chosen = speed["defaults"], speed.get("defaults_chosen", {})
    md = ["## The particle time step and sampling cadence", "",
          "Each extremum's shift from the dt = 0.05, tau/200 run against what the rule allows: a tenth of its "
          "resolution error (its distance from the continuum) or the chaos floor (the largest shift any of three "
          "random 1e-9 nudges of the lattice causes), whichever is larger. 'worst' is the largest shift/allowed over the four extrema: the rule "
          "holds at 1 or below.", "",
          "| method | n | dt | cadence | steps | wall s | energy drift | t_max shift | K_max shift | t_min shift | "
          "K_min shift | worst |", "|---" * 12 + "|"]
    for r in rows:
        md.append(f"| {r['method']} | {r['n']} | {r['dt']} | {r['cadence']} | {r['steps']} | {r['wall_s']:.1f} | "
                  f"{r['drift']:.2g} | {_shift_cells(r)} | {r['worst_ratio']:.2f} |")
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
          "| n | cfl | steps | wall s | status | t_max shift | K_max shift | t_min shift | K_min shift | worst | "
          "worst aspect | inverted |", "|---" * 12 + "|"]
    for r in rows:
        md.append(f"| {r['n']} | {r['cfl']} | {r['steps']} | {r['wall_s']:.1f} | {r['status']} | {_shift_cells(r)} | "
                  f"{number(r['worst_ratio'], '{:.3g}') if r['status'] == 'ok' else 'inf'} | "
                  f"{number(r.get('aspect'), '{:.3g}')} | {number(r.get('inverted'), '{}')} |")
    md += ["", f"Largest cfl meeting the rule at every size, with the next larger one still running: "
           f"{speed.get('cfl_chosen')}.", ""]
    return md


def measured(speed: dict, key: str) -> str:
    """What measured a part of speed.json: its command, commit and date (blank line if unknown)."""
    m = (speed.get("measured") or {}).get(key)
    if not m:
        return "Measured before speed.json recorded its commits."
    dirty = " with uncommitted changes" if m.get("dirty") else ""
    return f"Measured by `{m.get('command')}` at commit {m.get('commit')}{dirty}, {m.get('date')}."


def step_parts_md(speed: dict) -> list[str]:
    """The in-process decomposition of SPAM's step (``--part step-parts``)."""
    rows = speed["step_parts"]
    md = ["## Where SPAM's step goes, inside one process", "", measured(speed, "step_parts"),
          "One process per wait policy holds a LAMMPS session per side on the same lattice and runs them in turn, "
          f"{rows[0]['rounds']} rounds; each side adds one thing to the one before, and each cell is its rate against "
          "LAMMPS alone in the same round: median (quartiles). *LAMMPS alone*: the deck as plain lmp runs it. "
          "*Hook*: the in-run hook at every sample step, doing nothing. *Energy*: the pair style's energy tally on the "
          "sample steps, read there. *Samples*: SPAM's samples without K. *K*: K at every k-th sample, the Table I "
          "scene's samples (without the extra ones around K's turns).", "",
          "| n | idle OpenMP threads | steps a run | LAMMPS alone ms/step | + hook | + energy | + samples | + K (the scene) "
          "| K evaluated |", "|---" * 9 + "|"]

    def cell(v):
        return f"{v['rate_over_lammps']:.3f} ({v['rate_quartiles'][0]:.3f}-{v['rate_quartiles'][1]:.3f})"

    for r in rows:
        s_ = r["sides"]
        md.append(f"| {r['n']} | {r['policy']} | {r['steps_per_run']} | {s_['lammps']['ms_per_step']:.2f} | "
                  + " | ".join(cell(s_[k]) for k in ("hook", "energy", "samples", "scene"))
                  + f" | every {r['k_every']} samples of {r['sample_every_steps']} steps |")
    return md + [""]


def speed_md(speed: dict) -> list[str]:
    """Whole-process speed (``--part speed``) and the busy-machine table (``--part busy``)."""
    md = []
    if "per_step" in speed:
        spin, rounds = speed["per_step"][0].get("spin_count"), speed["per_step"][0].get("rounds")
        md += ["## Per step, start-up excluded", "", measured(speed, "per_step"),
               "Each side a whole process at two run lengths; a step is the difference over the steps between them; "
               f"a ratio per alternating round{f' ({rounds} rounds)' if rounds else ''}: median (range).", "",
               "Three sides say where SPAM's gap to lmp comes from. *Without K samples*: the same run for a scene of "
               "the energy alone (the guard's energy, and the pair style's energy tally at every sample step, stay). "
               "*lmp, energy tallied*: plain lmp with its thermo output at SPAM's sample steps, where the pair style "
               "tallies the energy, as SPAM's run must at every sample: the best rate a run that records the energy "
               "there can reach. *Threads spinning*: SPAM with LAMMPS's idle OpenMP threads spinning "
               f"(GOMP_SPINCOUNT{'=' + str(spin) if spin else ''}) before they sleep, instead of sleeping at once "
               "(the package's default, chosen for a busy machine: docs/decisions.md, Threads).", "",
               "| n | steps | lmp ms/step | SPAM ms/step | SPAM_M ms/step | SPAM / lmp rate | SPAM without K samples / lmp "
               "rate | lmp, energy tallied / lmp rate | SPAM, threads spinning / lmp rate | SPAM_M / SPAM | "
               "whole process lmp / SPAM | imports s | numba s | set-up s | K samples s |",
               "|---" * 15 + "|"]

        def ratio(r, key, range_key):
            return f"{r[key]:.2f} ({r[range_key][0]:.2f}-{r[range_key][1]:.2f})" if key in r else "-"

        for r in speed["per_step"]:
            s_ = r["startup"]
            md.append(f"| {r['n']} | {r['steps']} | {r['step_ms']['lmp']:.2f} | {r['step_ms']['spam']:.2f} | "
                      f"{r['step_ms']['spam_m']:.2f} | {ratio(r, 'spam_rate_over_lmp', 'spam_rate_range')} | "
                      f"{ratio(r, 'spam_no_k_rate_over_lmp', 'spam_no_k_rate_range')} | "
                      f"{ratio(r, 'lmp_tally_rate_over_lmp', 'lmp_tally_rate_range')} | "
                      f"{ratio(r, 'spam_spin_rate_over_lmp', 'spam_spin_rate_range')} | "
                      f"{ratio(r, 'spam_m_over_spam', 'spam_m_range')} | {r['whole_process_lmp_over_spam']:.2f} | "
                      f"{s_['imports_s']:.2f} | {s_['numba_s']:.2f} | {s_['run_s'] - s_['loop_s']:.2f} | "
                      f"{s_['sample_s']:.2f} |")
        md.append("")
    if "step_parts" in speed:
        md += step_parts_md(speed)
    if "spam_vs_lmp" in speed:
        md += ["## SPAM against plain lmp, whole process", "",
               "| n | steps | lmp s | expansion run spam s | lmp atom-steps/s | ours | ours / lmp | pairs: median (range) |",
               "|---" * 8 + "|"]
        md += [f"| {r['n']} | {r['steps']} | {r['lmp_s']:.2f} | {r['expansion_s']:.2f} | {r['lmp_atom_steps_per_s']:.3g} | "
               f"{r['expansion_atom_steps_per_s']:.3g} | {r['ratio']:.2f} | {pair_text(r)} |" for r in speed["spam_vs_lmp"]]
        md.append("")
    if "spam_m_vs_spam" in speed:
        md += ["## SPAM_M against SPAM, whole process, warm, the same dt", "",
               "| n | dt | steps | SPAM s | SPAM_M s | SPAM ms/step | SPAM_M ms/step | SPAM_M / SPAM | pairs: median (range) |",
               "|---" * 9 + "|"]
        md += [f"| {r['n']} | {r['dt']} | {r['steps']} | {r['spam_s']:.2f} | {r['spam_m_s']:.2f} | "
               f"{r['spam_ms_per_step']:.2f} | {r['spam_m_ms_per_step']:.2f} | {r['ratio']:.2f} | {pair_text(r)} |"
               for r in speed["spam_m_vs_spam"] if "steps" in r]
        md.append("")
    if "cold_start" in speed:
        md += ["## A cold start (numba's cache empty) against a warm one", "",
               "| method | n | t_end | cold s | warm s | compilation |", "|---" * 6 + "|"]
        md += [f"| {r['method']} | {r['n']} | {r['t_end']:.4g} | {r['cold_s']:.2f} | {r['warm_s']:.2f} | "
               f"{r['compile_s']:.2f} s |" for r in speed["cold_start"]]
        md.append("")
    if "skin" in speed:
        md += ["## The neighbour skin", "", "| n | dt | skin | SPAM (lmp) s | SPAM_M s |", "|---" * 5 + "|"]
        md += [f"| {r['n']} | {r['dt']} | {r['skin']} | {r['spam_lmp_s']:.2f} | {r['spam_m_s']:.2f} |"
               for r in speed["skin"]]
        md.append("")
    if "mdanalysis" in speed:
        md += ["## The MDAnalysis path", "", "| N | workers | frames | wall s | frames/s |", "|---" * 5 + "|"]
        md += [f"| {r['N']} | {r['workers']} | {r['frames']} | {r['wall_s']:.1f} | {r['frames_per_s']:.2f} |"
               for r in speed["mdanalysis"]]
        md.append("")
    if "trajectory" in speed:
        md += ["## The trajectory path: run with a trajectory, then ke_history", "", measured(speed, "trajectory"),
               "A frame every 1.2 time units; ke_history in-process; bare: MDAnalysis reading the same frames' "
               "positions, velocities and double columns; pipeline: the run plus `analysis/ke_history.py` as a process.", "",
               "| N | t_end | format | frames | run s (in-situ s) | ke_history s/frame | bare s/frame | ratio | kB/frame | "
               "read MB/s | pipeline s | / in-situ |", "|---" * 12 + "|"]
        md += [f"| {r['N']} | {r['t_end']:g} | {r['format']} | {r['frames']} | {r['run_s']:.1f} ({r['insitu_s']:.1f}) | "
               f"{r['ke_history_s_per_frame']:.3f} | {r['bare_s_per_frame']:.3f} | {r['over_bare']:.2f} | "
               f"{r['bytes_per_frame'] / 1e3:.0f} | {r['read_bytes_per_s'] / 1e6:.0f} | {r['pipeline_s']:.1f} | "
               f"{r['pipeline_over_insitu']:.2f} |" for r in speed["trajectory"]]
        md.append("")
    if "cluster" in speed:
        c = speed["cluster"]
        md += [f"## Table I's sweep on a process pool and on Dask ({c['table']} table, {c['rows']} rows)", "",
               measured(speed, "cluster"),
               f"Each way {c['repeat']} time(s) in turn, each from nothing; ratio: median against the process pool's.", "",
               "| way | wall s | median s | ratio | rows identical to the process pool's |", "|---" * 5 + "|"]
        md += [f"| {w['way']} | {', '.join(f'{v:.1f}' for v in w['walls'])} | {w['median_s']:.1f} | {w['ratio']:.2f} | "
               f"{'yes' if w['rows_identical'] else 'NO'} |" for w in c["ways"]]
        md.append("")
    if "busy" in speed:
        md += ["## A busy machine", "", "Median of three whole-process runs at n = 64, alone and beside a busy loop.", "",
               "| method | threads | OMP_WAIT_POLICY | numba layer | alone s | beside a busy loop s | slowdown |",
               "|---" * 7 + "|"]
        rows = speed["busy"]
        for r in rows:
            if r["competing_process"]:
                continue
            twin = next(b for b in rows if b["competing_process"] and all(b[k] == r[k] for k in
                        ("method", "threads", "wait_policy", "threading_layer")))
            md.append(f"| {r['method']} | {r['threads']} | {r['wait_policy']} | {r['threading_layer']} | {r['median_s']:.2f} | "
                      f"{twin['median_s']:.2f} | {twin['median_s'] / r['median_s']:.2f}x |")
        md.append("")
    return md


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
          "from the methods it measures. Its own uncertainty (the spread of the extrapolations):", "",
          "| quantity | reference | its uncertainty | levels |", "|---|---|---|---|",
          f"| history K/M(t/L), t/L <= {WINDOW} | - | {ref['history_err']:.3%} of max K/M | "
          f"{', '.join(map(str, ref.get('history_sizes', ref['levels'])))} |",
          f"| early history, t/L <= {EARLY} | - | {ref['early_err']:.3%} of max K/M | "
          f"{', '.join(map(str, ref.get('early_sizes', ref['levels'])))} |"]
    for metric, key in (("err_tmax", "t_max_L"), ("err_kmax", "K_max_M"), ("err_tmin", "t_min_L"), ("err_kmin", "K_min_M")):
        sizes = ", ".join(map(str, ref.get("sizes", {}).get(key, ref["levels"])))
        md.append(f"| {key} | {ref['extrema'][key]:.6g} | {bands[metric]:.3%} | {sizes} |")
    md += ["", "Errors: " + "; ".join(f"`{k}`: {v}" for k, v in TITLES.items()) + ". Wall time: the whole "
           "`expansion.run` call (start-up, numba and LAMMPS set-up included) of the `bench` scene, which records K "
           "alone to t/L = 0.95.", "", "![Pareto](pareto.png)", ""]
    for metric in METRICS:
        md += [f"## Cheapest run at each target: {TITLES[metric]}", "",
               "Measured points only; where no point reaches a target, the estimate from the power-law fit "
               "is marked as such.", ""]
        md += pareto_table(rows, metric, bands[metric])
        md.append("")
    md += ["## Every point", "", "| method | setting | n | steps | wall s | early | history | K_max | t_max | K_min | t_min | "
           "status | reused |", "|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    pct = lambda v: "-" if not math.isfinite(v) else f"{v:.2%}"
    for r in rows:
        md.append(f"| {label_of(r['method'])} | {r['setting']} | {r['n']} | {r['steps']} | {r['wall_s']:.3g} | "
                  f"{pct(r['err_early'])} | {pct(r['err_hist'])} | {pct(r['err_kmax'])} | {pct(r['err_tmax'])} | {pct(r['err_kmin'])} | "
                  f"{pct(r['err_tmin'])} | {r['status']} | {'yes' if r['reused'] else 'no'} |")
    return md + [""]
