"""The dependency rule, read from the package's own imports (module level and function level alike).

    cli -> studies -> api -> writer -> {methods, analysis, plotting} -> core

Nothing imports upward or sideways between methods, analysis and plotting; no import circles; no
function-local imports except those that defer a heavy or order-sensitive module, each named here
with its reason.
"""
import ast
import os
import subprocess
import sys
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[2] / "src"
RANK = {"core": 0, "methods": 1, "analysis": 1, "plotting": 1, "writer": 1.5, "api": 2, "studies": 3, "cli": 4}
DOWN_TO_METHODS = {  # studies that measure the methods' own kernels and LAMMPS sessions, below the API on purpose
    "expansion.studies.lagrange_failure": "steps the Lagrange solver by hand to read each step's per-zone heating",
    "expansion.studies.warmup": "compiles the Lagrange ALE's kernels alone, apart from the force kernels another "
    "process compiles",
}
LOCAL_OK = {  # (module, imported) -> why the import waits for its function
    ("expansion.plotting", "matplotlib"): "heavy (about 0.5 s); a run that draws nothing never loads it",
    ("expansion.plotting", "matplotlib.pyplot"): "the same, after selecting the Agg backend",
    ("expansion.plotting", "matplotlib.collections"): "the same",
    ("expansion.methods.lammps.runner", "lammps"): "liblammps.so needs libmpi.so.12 loaded with RTLD_GLOBAL first",
    ("expansion.methods.fv.solver", "pyro"): "0.44 s to import (it loads matplotlib); only fv runs need it",
    ("expansion.methods.fv.solver", "expansion.methods.fv.tracing"): "the drop-ins import pyro at module level (1 s "
    "with matplotlib): only a run of fv's default solver loads them",
    ("expansion.core.runtime", "numba"): "importing expansion leaves numba's configuration alone: configure() sets it",
    ("expansion.core.runtime", "llvmlite.binding"): "the same, for the LLVM option",
    ("expansion.core.runtime", "numba.np.arraymath"): "loaded with scipy held back, inside configure() on purpose",
    ("expansion.methods.lammps.trajectory", "MDAnalysis"): "a second to import; only a run writing H5MD needs it",
    ("expansion.methods.lammps.trajectory", "MDAnalysis.coordinates.H5MD"): "the same",
    ("expansion.methods.lammps.trajectory", "h5py"): "the same",
    ("expansion.core.pool", "distributed"): "dask's import takes a second; only --scheduler needs it",
    ("expansion.cli", "expansion.analysis.ke_history"): "MDAnalysis takes a second to import; only ke-history needs it",
}


def _modules():
    out = {}
    for p in (SRC / "expansion").rglob("*.py"):
        rel = p.relative_to(SRC).with_suffix("")
        name = ".".join(rel.parts[:-1] if rel.name == "__init__" else rel.parts)
        out[name] = (p, rel.name == "__init__")
    return out


def _layer(mod: str) -> str | None:
    parts = mod.split(".")
    return parts[1] if len(parts) > 1 and parts[1] in RANK else None


def _imports(mod, path, is_pkg, known):
    """(imported module, line, function-local?) for every import of the package's own modules and others."""
    tree = ast.parse(path.read_text())
    local_nodes = {id(n) for fn in ast.walk(tree) if isinstance(fn, (ast.FunctionDef, ast.AsyncFunctionDef))
                   for n in ast.walk(fn) if isinstance(n, (ast.Import, ast.ImportFrom))}
    for node in ast.walk(tree):
        if not isinstance(node, (ast.Import, ast.ImportFrom)):
            continue
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        else:
            base = mod if is_pkg else mod.rsplit(".", 1)[0]
            for _ in range(max(node.level - 1, 0)):
                base = base.rsplit(".", 1)[0]
            stem = (base + "." + node.module if node.module else base) if node.level else node.module
            names = [stem + "." + a.name if stem + "." + a.name in known else stem for a in node.names]
        for n in names:
            yield n, node.lineno, id(node) in local_nodes


def _own(name, known):
    while name and name not in known:
        name = name.rsplit(".", 1)[0] if "." in name else ""
    return name or None


def test_no_import_goes_up_or_sideways_and_none_hides_in_a_function():
    known = _modules()
    problems = []
    graph = {m: set() for m in known}
    for mod, (path, is_pkg) in known.items():
        for name, line, local in _imports(mod, path, is_pkg, known):
            target = _own(name, known)
            if local and (mod, name) not in LOCAL_OK and (mod, name.split(".")[0]) not in LOCAL_OK:
                problems.append(f"{mod}:{line} imports {name} inside a function")
            if target is None or target == mod:
                continue
            graph[mod].add(target)
            a, b = _layer(mod), _layer(target)
            if target == "expansion":
                problems.append(f"{mod}:{line} imports the top-level package (import the module itself)")
            elif a is None or b is None:
                continue   # the package __init__ re-exports
            elif RANK[b] > RANK[a]:
                problems.append(f"{mod}:{line} imports upward: {a} -> {b} ({target})")
            elif RANK[b] == RANK[a] and a != b:
                problems.append(f"{mod}:{line} imports sideways: {a} -> {b} ({target})")
            elif a == "studies" and b == "methods" and mod not in DOWN_TO_METHODS:
                problems.append(f"{mod}:{line} skips the API: studies -> methods ({target})")
    assert not problems, "\n".join(problems)
    # no circles (a package importing its own children is not one)
    seen, stack = set(), []

    def visit(m):
        if m in stack:
            raise AssertionError("import circle: " + " -> ".join(stack[stack.index(m):] + [m]))
        if m in seen:
            return
        stack.append(m)
        for t in graph[m]:
            if not (known[m][1] and t.startswith(m + ".")):
                visit(t)
        stack.pop()
        seen.add(m)
    for m in graph:
        visit(m)


@pytest.mark.parametrize("mod, why", sorted(LOCAL_OK.items()))
def test_each_allowed_local_import_still_exists(mod, why):
    module, imported = mod
    path, is_pkg = _modules()[module]
    assert any(local and (name == imported or name.startswith(imported + "."))
               for name, _, local in _imports(module, path, is_pkg, _modules())), (module, imported, why)


@pytest.mark.parametrize("mod", sorted(DOWN_TO_METHODS))
def test_each_waiver_to_skip_the_api_is_still_needed(mod):
    known = _modules()
    path, is_pkg = known[mod]
    assert any(_layer(_own(name, known) or "") == "methods" for name, _, _ in _imports(mod, path, is_pkg, known)), \
        f"{mod} no longer imports a method's module: remove its waiver"


def test_every_module_has_a_layer():
    assert [m for m in _modules() if m != "expansion" and _layer(m) is None] == []


def test_the_cli_and_the_methods_do_not_import_pyro_or_matplotlib():
    # about 1 s of every run's start-up: only fv (pyro) and drawing (matplotlib) may load them
    code = ("import sys, expansion.cli, expansion.methods; "
            "print(sorted(m for m in ('pyro', 'matplotlib', 'MDAnalysis') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[]"


def _fresh_python(code: str, **env) -> list[str]:
    """The words ``code`` prints in a fresh interpreter without the user's OMP_WAIT_POLICY and
    NUMBA_THREADING_LAYER (``env``: set these instead)."""
    base = {k: v for k, v in os.environ.items() if k not in ("OMP_WAIT_POLICY", "NUMBA_THREADING_LAYER")}
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=dict(base, **env),
                          check=True).stdout.split()


def test_import_changes_nothing_and_configure_sets_what_the_kernels_need():
    # `import expansion` once set OMP_WAIT_POLICY, numba's threading layer and an LLVM option and
    # touched sys.meta_path; now the import leaves the process alone and configure() (which every run
    # calls first) applies them; a user's own OMP_WAIT_POLICY / NUMBA_THREADING_LAYER are left alone
    code = ("import os, sys, numba\n"
            "env, path, layer = dict(os.environ), list(sys.meta_path), numba.config.THREADING_LAYER\n"
            "import expansion\n"
            "print(dict(os.environ) == env, list(sys.meta_path) == path, numba.config.THREADING_LAYER == layer,\n"
            "      'numba.np.arraymath' in sys.modules)\n"
            "expansion.configure()\n"
            "print(os.environ['OMP_WAIT_POLICY'], numba.config.THREADING_LAYER, list(sys.meta_path) == path)\n")
    assert _fresh_python(code) == ["True", "True", "True", "False", "PASSIVE", "workqueue", "True"]
    assert _fresh_python(code, OMP_WAIT_POLICY="ACTIVE", NUMBA_THREADING_LAYER="omp")[-3:] == ["ACTIVE", "omp", "True"]


def test_a_program_started_as_the_user_would_gets_the_users_environment_not_the_packages_settings():
    # the benchmarks start plain lmp in runtime.user_environ(): on libgomp's own wait policy, as a
    # user's lmp runs, unless the user chose one (then it is theirs, and kept)
    code = ("import expansion\nfrom expansion.core import runtime\nexpansion.configure()\n"
            "print(runtime.user_environ().get('OMP_WAIT_POLICY', '-'), runtime.user_environ().get('OMP_NUM_THREADS', '-'))\n")
    assert _fresh_python(code, OMP_NUM_THREADS="2") == ["-", "2"]
    assert _fresh_python(code, OMP_NUM_THREADS="1", OMP_WAIT_POLICY="ACTIVE") == ["ACTIVE", "1"]


def test_a_run_configures_the_process_before_its_first_kernel():
    code = ("import os, numba, expansion\n"
            "from expansion.core import runtime\n"
            "print(runtime.configured())\n"
            "expansion.run('euler', 12, scene=expansion.Scene.table1().with_(t_end=1.0), save=False)\n"
            "print(runtime.configured(), os.environ['OMP_WAIT_POLICY'], numba.config.THREADING_LAYER)\n")
    assert _fresh_python(code) == ["False", "True", "PASSIVE", "workqueue"]


def test_numba_loads_without_scipy_linalg_and_np_dot_still_compiles():
    # configure() loads numba.np.arraymath with scipy held back: a kernel's first call (a cache
    # load) then imports no scipy.linalg; the hold-back is gone afterwards, so a numba np.dot still
    # compiles (it imports scipy's BLAS itself) and scipy imports as usual
    code = (
        "import sys, numpy as np, numba, expansion\n"
        "expansion.configure()\n"
        "from expansion.core import kernels\n"
        "x = np.zeros((4, 2)); kernels.grid_fields(x, x, 20.0, 20, 6.0)\n"
        "print('scipy.linalg' in sys.modules, any(type(f).__name__ == '_HoldBackScipy' for f in sys.meta_path))\n"
        "dot = numba.njit(lambda a, b: np.dot(a, b))\n"
        "print(dot(np.ones(3), np.ones(3)), 'scipy.linalg' in sys.modules)\n"
        "import scipy.linalg; print(scipy.linalg.norm(np.ones(4)))\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.split() == ["False", "False", "3.0", "True", "2.0"]
