import inspect

import pytest

import expansion

# the tests call compiled kernels directly too: the process settings every run applies first
expansion.configure()


def lammps_available() -> bool:
    try:
        from expansion.methods.lammps.runner import lammps_module
        lammps_module()
        return True
    except Exception:
        return False


_SPAWNS = ("subprocess.", "Popen", "run_on_ranks", "mpiexec")


def _spawns(item) -> bool:
    """Whether a test starts another process: its own code, or a helper of its module that it calls,
    names one of _SPAWNS."""
    def names_one(fn) -> bool:
        try:
            return any(s in inspect.getsource(fn) for s in _SPAWNS)
        except (OSError, TypeError):
            return False

    fn = item.function
    helpers = [getattr(item.module, n) for n in fn.__code__.co_names if inspect.isfunction(getattr(item.module, n, None))]
    return names_one(fn) or any(names_one(h) for h in helpers)


def pytest_collection_modifyitems(config, items):
    for item in items:
        if _spawns(item):
            item.add_marker(pytest.mark.subprocess)
    if lammps_available():
        return
    skip = pytest.mark.skip(reason="LAMMPS cannot be loaded here")
    for item in items:
        if "lammps" in item.keywords:
            item.add_marker(skip)


@pytest.fixture
def said(caplog):
    """The package's log messages (INFO and up) so far, as a function: ``said()`` -> [text]."""
    import logging
    caplog.set_level(logging.INFO, logger="expansion")
    return lambda: [r.getMessage() for r in caplog.records if r.name.startswith("expansion")]


@pytest.fixture
def figures(monkeypatch):
    """The figures the package saves, caught on their way to ``plotting.save_png``: a list of
    matplotlib Figures (their axes, lines and collections are what was drawn)."""
    from expansion import plotting
    caught = []
    real = plotting.save_png

    def catch(fig, path):
        caught.append(fig)
        return real(fig, path)
    monkeypatch.setattr(plotting, "save_png", catch)
    return caught
