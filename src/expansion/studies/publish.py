"""`expansion docs`: copy the pages the commands generated into the documentation.

docs/validation.md is `results/table1.md` (Table I, the continuum limits); docs/reliability.md
gathers `results/stress/`: STRESS.md, ENVELOPE.md, lagrange-failure/FAILURE.md, DISORDER.md and
INPUT.md, whichever exist, their pictures copied beside into docs/img/. Each page keeps the stamp
its command wrote (command, commit, date, machine); nothing is edited by hand. Only the two pages
and the pictures named here are written, each by a rename.
"""
from __future__ import annotations

import re
from pathlib import Path

from expansion.core.errors import InputError
from expansion.core.record import atomic_write

RELIABILITY = ("STRESS.md", "ENVELOPE.md", "lagrange-failure/FAILURE.md", "DISORDER.md", "INPUT.md")


def _shift(text: str) -> str:
    """A generated page's headings one level down, to sit under the published page's title."""
    return re.sub(r"^(#+) ", lambda m: "#" + m.group(1) + " ", text, flags=re.M)


def publish(root: str = "results", docs: str = "docs", out=print) -> list[Path]:
    root_p, docs_p = Path(root), Path(docs)
    if not docs_p.is_dir():
        raise InputError(f"{docs} is not a folder (the documentation folder to publish into)")
    written = []
    table = root_p / "table1.md"
    if table.exists():
        body = "# Validation: Table I and the continuum limit\n\nCopied by `expansion docs` from `results/table1.md`.\n\n"
        written.append(atomic_write(docs_p / "validation.md", lambda f: f.write(body + _shift(table.read_text()))))
    parts = []
    for name in RELIABILITY:
        page = root_p / "stress" / name
        if not page.exists():
            continue
        text = page.read_text()
        for img in re.findall(r"!\[[^\]]*\]\(([^)]+\.png)\)", text):
            src = page.parent / img
            if src.exists():
                target = docs_p / "img" / f"{page.parent.name}-{Path(img).name}"
                target.parent.mkdir(exist_ok=True)
                data = src.read_bytes()
                written.append(atomic_write(target, lambda f, d=data: f.write(d), binary=True))
                text = text.replace(f"]({img})", f"](img/{target.name})")
        parts.append(_shift(text))
    if parts:
        body = ("# Reliability: stress tests, the envelope, the Lagrange failure, the disorder onset\n\n"
                "Copied by `expansion docs` from `results/stress/`.\n\n")
        written.append(atomic_write(docs_p / "reliability.md", lambda f: f.write(body + "\n".join(parts))))
    if not written:
        raise InputError(f"nothing to publish: no table1.md or stress pages under {root}")
    for p in written:
        out(f"wrote {p}")
    return written
