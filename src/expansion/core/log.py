"""The package's messages go through :mod:`logging`, one logger per module under ``expansion``.

A study says what it is doing (``log.info``: a row finished, a page written), what went wrong but
not fatally (``log.warning``), and what a developer wants when chasing something (``log.debug``).
The library is quiet unless asked: the package's logger has a ``NullHandler`` and nothing else, so
``import expansion`` prints nothing and Python's last-resort handler stays silent; a program that
wants the messages configures logging as usual (``logging.basicConfig(level=logging.INFO)``). The
CLI calls :func:`to_terminal`: information on stdout, warnings and errors on stderr, ``-v`` adds the
debug messages, ``--quiet`` keeps only warnings and errors. Progress bars are tqdm's, apart from
this.
"""
from __future__ import annotations

import logging
import sys

ROOT = "expansion"


class _Below(logging.Filter):
    """Passes the records below ``level`` (the stdout handler's: warnings go to stderr)."""

    def __init__(self, level: int):
        super().__init__()
        self.level = level

    def filter(self, record: logging.LogRecord) -> bool:
        return record.levelno < self.level


class _Prefixed(logging.Formatter):
    """``expansion: warning: ...`` (the CLI's one-line form)."""

    def format(self, record: logging.LogRecord) -> str:
        return f"expansion: {record.levelname.lower()}: {record.getMessage()}"


def to_terminal(level: int = logging.INFO):
    """The CLI's handlers on the package's logger: ``level`` and above, information to stdout as
    its text alone, warnings and errors to stderr as ``expansion: warning: ...``. Returns the undo
    (the logger as it was: main() runs more than once in a test process)."""
    logger = logging.getLogger(ROOT)
    before = (logger.level, logger.propagate)
    out = logging.StreamHandler(sys.stdout)
    out.addFilter(_Below(logging.WARNING))
    out.setFormatter(logging.Formatter("%(message)s"))
    err = logging.StreamHandler(sys.stderr)
    err.setLevel(logging.WARNING)
    err.setFormatter(_Prefixed())
    for h in (out, err):
        logger.addHandler(h)
    logger.setLevel(level)
    logger.propagate = False

    def undo():
        for h in (out, err):
            logger.removeHandler(h)
        logger.setLevel(before[0])
        logger.propagate = before[1]
    return undo
