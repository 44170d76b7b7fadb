"""The wheel's one build step beyond pyproject.toml: package data built from the top-level folders.

``lammps_inputs/`` (the decks, for plain ``lmp`` users) and ``analysis/`` (the scripts users run
on finished runs) stay at the top of the repository; the wheel carries a copy of each inside the
package, as ``expansion/lammps_inputs/`` and ``expansion/analysis_scripts/``, where
``expansion.core.resources`` finds them (docs/decisions.md, "A self-contained wheel").
"""
from pathlib import Path

from setuptools import setup
from setuptools.command.build_py import build_py

HERE = Path(__file__).resolve().parent
COPIES = {"lammps_inputs": "lammps_inputs", "analysis": "analysis_scripts"}   # top level -> under expansion/


class build_py_with_data(build_py):
    """build_py, then the top-level folders' files copied into the built package."""

    def run(self):
        super().run()
        for top, inside in COPIES.items():
            target = Path(self.build_lib) / "expansion" / inside
            target.mkdir(parents=True, exist_ok=True)
            for f in sorted((HERE / top).iterdir()):
                if f.is_file() and not f.name.startswith("."):
                    self.copy_file(str(f), str(target / f.name))


setup(cmdclass={"build_py": build_py_with_data})
