"""A built wheel is the whole package: installed into a folder of its own, outside the repository, it
runs a particle method (the LAMMPS decks travel in it), analyses the run's trajectory with `expansion
ke-history`, and writes the decks a plain-lmp user needs with `expansion decks`."""
import json
import os
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def installed(tmp_path_factory):
    """(site folder, environment) of the wheel built from this checkout, installed with --target."""
    tmp = tmp_path_factory.mktemp("wheel")
    subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation", "-q", "-w",
                    str(tmp / "dist"), str(REPO)], check=True, capture_output=True, cwd=tmp)
    wheel = next((tmp / "dist").glob("expansion-*.whl"))
    site = tmp / "site"
    subprocess.run([sys.executable, "-m", "pip", "install", "--no-deps", "-q", "--target", str(site), str(wheel)],
                   check=True, capture_output=True, cwd=tmp)
    env = dict(os.environ, PYTHONPATH=str(site))
    return wheel, site, env


def _expansion(args, env, cwd):
    return subprocess.run([sys.executable, "-m", "expansion.cli", *args], capture_output=True, text=True,
                          env=env, cwd=cwd)


def test_the_wheel_carries_the_decks_the_analysis_and_every_package(installed):
    wheel, site, _ = installed
    names = set(zipfile.ZipFile(wheel).namelist())
    for deck in (REPO / "lammps_inputs").iterdir():
        assert f"expansion/lammps_inputs/{deck.name}" in names
    assert "expansion/analysis_scripts/ke_history.py" in names
    src = REPO / "src"
    for init in src.rglob("__init__.py"):
        assert init.relative_to(src).as_posix() in names        # no subpackage left behind
    assert "expansion/core/data/continuum.json" in names             # the shipped continuum


@pytest.mark.lammps
def test_a_particle_run_its_trajectory_and_the_decks_from_the_wheel_outside_the_repo(installed, tmp_path):
    _, site, env = installed
    work = tmp_path / "elsewhere"
    work.mkdir()
    where = subprocess.run([sys.executable, "-c", "import expansion, expansion.core.resources as r; "
                            "print(expansion.__file__); print(r.decks()); print(r.checkout())"],
                           capture_output=True, text=True, env=env, cwd=work, check=True).stdout.split("\n")
    assert where[0].startswith(str(site)) and where[1].startswith(str(site)) and where[2] == "None"
    r = _expansion(["run", "spam", "--n", "16", "--t-end", "10", "--dump-every", "2", "--quiet", "--out", "r"],
                   env, work)
    assert r.returncode == 0, r.stderr
    meta = json.loads((work / "r" / "summary.json").read_text())
    assert meta["status"] == "ok" and meta["code"]["commit"] is None    # a wheel: no checkout to name
    k = _expansion(["ke-history", "r"], env, work)
    assert k.returncode == 0, k.stderr
    assert "6 frames (double precision" in k.stdout and "max |dK| / K_max" in k.stdout
    d = _expansion(["decks", "--out", "mine"], env, work)
    assert d.returncode == 0, d.stderr
    for deck in (REPO / "lammps_inputs").iterdir():
        assert (work / "mine" / "lammps_inputs" / deck.name).read_bytes() == deck.read_bytes()
    assert (work / "mine" / "analysis" / "ke_history.py").read_bytes() == (REPO / "analysis" / "ke_history.py").read_bytes()
