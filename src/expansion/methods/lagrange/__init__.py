"""Lagrange: the moving quadrilateral grid (``solver``), its compiled kernels (``kernels``), the ALE step
(``ale``) and the NumPy definition of every step (``reference``)."""
from expansion.methods.lagrange.solver import VISCOSITIES, LagrangeSolver, Params, memory_bytes, run  # noqa: F401
