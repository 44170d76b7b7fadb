"""fv: the inviscid continuum by pyro-hydro (``solver``), with a compiled drop-in for pyro's
characteristic tracing (``tracing``)."""
from expansion.methods.fv.solver import (ARTIFACT, RIEMANN, SOLVERS, FVSolver, Params, libraries,  # noqa: F401
                                         memory_bytes, run)
