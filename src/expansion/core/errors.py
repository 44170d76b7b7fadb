"""The errors a user can meet, each with its exit code at the command line.

* :class:`InputError` - bad input (an unknown method or option, n too small,
  a non-positive or non-finite number, a results folder that is not ours, a
  missing or corrupt file): exit 2, one line, nothing written.
* an unstable run is not an exception: it returns a Record whose status is
  ``unstable`` (history kept); the CLI exits 3.
* ``KeyboardInterrupt`` (Ctrl-C, SIGTERM): no result written; exit 130.
* :class:`LammpsError` - LAMMPS stopped a run with an ERROR line; the
  particle loop reports it as the run's instability.
* :class:`PluginError` - a plugin method's own code raised: exit 1, one line naming the plugin,
  its distribution and where (``--traceback`` shows the whole traceback); a study marks that
  plugin's rows failed and writes its tables.
* anything else is a bug: exit 1, "internal error: ...; please report".
"""
from __future__ import annotations


class InputError(ValueError):
    """Bad input from the user (exit code 2). A ValueError, so ``except ValueError`` still catches it."""


class LammpsError(RuntimeError):
    """LAMMPS refused a command or stopped a run; the message is its ERROR line."""


class ExpansionWarning(UserWarning):
    """Something the user should know that does not stop the run (e.g. ``--resume`` found no checkpoint)."""


class ContractError(TypeError):
    """A method breaks the method interface (a member missing, an observer of no known quantity, a
    column of the wrong name, a state that cannot be checkpointed): the message says which and what
    is known (docs/writing-a-method.md)."""


class PluginError(RuntimeError):
    """A plugin method's code raised. The message names the plugin, its distribution and the line;
    ``trace`` holds the whole traceback as text (it survives pickling to a study's parent process)."""

    trace: str = ""
