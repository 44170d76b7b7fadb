"""Every example runs (a smoke test on tiny sizes and short times)."""
import importlib.util
from pathlib import Path

import pytest

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def _load(name):
    spec = importlib.util.spec_from_file_location(f"example_{name}", EXAMPLES / f"{name}.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@pytest.mark.lammps
@pytest.mark.parametrize("name", ["spam", "spam_m"])
def test_particle_examples(name):
    _load(name).main(n=16, t_end=2.0)


def test_euler_example():
    assert len(_load("euler").main(n=12, t_end=2.0)) == 4


def test_lagrange_example(monkeypatch, tmp_path):
    monkeypatch.chdir(tmp_path)
    _load("lagrange").main(n=12, t_end=2.0)
    assert (tmp_path / "results" / "examples" / "lagrange-n12-controls" / "mesh-final.png").exists()


def test_convergence_example():
    k, t = _load("convergence").main("euler", 48)
    assert 0.05 < k < 0.2 and 0.2 < t < 0.5
