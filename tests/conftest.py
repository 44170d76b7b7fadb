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


def pytest_collection_modifyitems(config, items):
    if lammps_available():
        return
    skip = pytest.mark.skip(reason="LAMMPS cannot be loaded here")
    for item in items:
        if "lammps" in item.keywords:
            item.add_marker(skip)
