"""`expansion docs`: copy the pages the commands generated into the documentation.

docs/validation.md is `results/table1.md` (Table I, the continuum limits) followed by the pages of
`expansion verify` (`results/verify/RIEMANN.md`, `FREE_EXPANSION.md`); docs/run-time-vs-error.md is
`results/bench/BENCH.md` (run time against error, the defaults' rules) with its pictures; docs/reliability.md
gathers `results/stress/`: STRESS.md, ENVELOPE.md, lagrange-failure/FAILURE.md, DISORDER.md and
INPUT.md, whichever exist, their pictures copied beside into docs/img/. Each page keeps the stamp
its command wrote (command, commit, date, machine); nothing is edited by hand. Each method page
(docs/methods/<method>.md) gets its options table from the method's Params, between its two
option markers (a page without them is left alone; a missing page is created with the table).
(docs/performance.md is the timing suite's, written by ``make benchmarks``, not by this command.)
Only the pages and the pictures named here are written, each by a rename.
"""
from __future__ import annotations

import dataclasses
import logging
import re
from pathlib import Path

import expansion.api as api
from expansion.core.errors import InputError
from expansion.core.record import atomic_write
from expansion.core.text import table

log = logging.getLogger(__name__)

OPTIONS_BEGIN, OPTIONS_END = "<!-- options:begin (expansion docs) -->", "<!-- options:end -->"
RELIABILITY = ("STRESS.md", "ENVELOPE.md", "lagrange-failure/FAILURE.md", "DISORDER.md", "INPUT.md")
VERIFY = ("RIEMANN.md", "FREE_EXPANSION.md")


def _shift(text: str) -> str:
    """A generated page's headings one level down, to sit under the published page's title."""
    return re.sub(r"^(#+) ", lambda m: "#" + m.group(1) + " ", text, flags=re.M)


def options_table(method) -> str:
    """The markdown table of a method's options: flag, default, choices, meaning (from its Params)."""
    rows = []
    for f in dataclasses.fields(method.Params):
        m = f.metadata
        boolean = isinstance(f.default, bool)
        flag = ("--[no-]" if boolean else "--") + f.name.replace("_", "-")
        default = ("on" if f.default else "off") if boolean else f"{f.default:g}" if isinstance(f.default, float) \
            else str(f.default)
        choices = ", ".join(m["choices"]) if m.get("choices") else ""
        rows.append([f"`{flag}`", default, choices, m.get("help", "").replace("|", "/")])
    return "\n".join(table(["option", "default", "choices", "meaning"], rows))


def method_pages(docs_p: Path) -> list[Path]:
    """Each method page's options table, regenerated between its markers (see the module docstring);
    a page for a built-in method without one (a plugin's only where its page exists)."""
    written = []
    folder = docs_p / "methods"
    folder.mkdir(exist_ok=True)
    for name, m in api.methods().items():
        page = folder / f"{name}.md"
        block = f"{OPTIONS_BEGIN}\n{options_table(m)}\n{OPTIONS_END}"
        if not page.exists() and m.origin != "built-in":
            continue            # a plugin installed here is not the docs' business unless it has a page
        if not page.exists():
            text = f"# {m.label}: {m.summary}\n\n`expansion run {name} --n N`.\n\n## Options\n\n{block}\n"
        else:
            text = page.read_text()
            if OPTIONS_BEGIN not in text or OPTIONS_END not in text:
                continue
            head, rest = text.split(OPTIONS_BEGIN, 1)
            text = head + block + rest.split(OPTIONS_END, 1)[1]
        written.append(atomic_write(page, lambda f, t=text: f.write(t)))
    return written


def _pictures(page: Path, docs_p: Path, written: list) -> str:
    """``page``'s text with each PNG it shows copied into docs/img/ and its link pointed there."""
    text = page.read_text()
    for img in re.findall(r"!\[[^\]]*\]\(([^)]+\.png)\)", text):
        src = page.parent / img
        if src.exists():
            target = docs_p / "img" / f"{page.parent.name}-{Path(img).name}"
            target.parent.mkdir(exist_ok=True)
            data = src.read_bytes()
            written.append(atomic_write(target, lambda f, d=data: f.write(d), binary=True))
            text = text.replace(f"]({img})", f"](img/{target.name})")
    return text


def publish(root: str = "results", docs: str = "docs") -> list[Path]:
    root_p, docs_p = Path(root), Path(docs)
    if not docs_p.is_dir():
        raise InputError(f"{docs} is not a folder (the documentation folder to publish into)")
    written = []
    table = root_p / "table1.md"
    if table.exists():
        body = ("# Validation: Table I, the continuum limit, and the exact answers\n\nCopied by `expansion docs` from "
                "`results/table1.md` and the pages of `expansion verify` (`results/verify/`).\n\n" + _shift(table.read_text()))
        for name in VERIFY:
            page = root_p / "verify" / name
            if page.exists():
                body += "\n" + _shift(_pictures(page, docs_p, written))
        written.append(atomic_write(docs_p / "validation.md", lambda f, b=body: f.write(b)))
    bench = root_p / "bench" / "BENCH.md"
    if bench.exists():
        text = _pictures(bench, docs_p, written)
        body = "# Run time against error\n\nCopied by `expansion docs` from `results/bench/BENCH.md`.\n\n"
        written.append(atomic_write(docs_p / "run-time-vs-error.md", lambda f: f.write(body + _shift(text))))
    parts = []
    for name in RELIABILITY:
        page = root_p / "stress" / name
        if not page.exists():
            continue
        parts.append(_shift(_pictures(page, docs_p, written)))
    if parts:
        body = ("# Reliability: stress tests, the envelope, the Lagrange failure, the disorder onset\n\n"
                "Copied by `expansion docs` from `results/stress/`.\n\n")
        written.append(atomic_write(docs_p / "reliability.md", lambda f: f.write(body + "\n".join(parts))))
    if not written:
        raise InputError(f"nothing to publish: no table1.md or stress pages under {root}")
    written += method_pages(docs_p)
    for p in written:
        log.info(f"wrote {p}")
    return written
