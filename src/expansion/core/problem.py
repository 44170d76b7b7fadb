"""Problem: the physics and the initial state (docs/physics.md sections 1, 2 and 6).

A :class:`Problem` is frozen: it says *what* is simulated, never *how*. The
same Problem feeds every method; particle methods ask for :meth:`Problem.lattice`
and grid methods for :meth:`Problem.grid_points` / :meth:`Problem.mapped_mesh`.

Conventions (docs/physics.md section 1): two dimensions, periodic square cell of side
L centred on the origin, coordinates in [-L/2, L/2); ideal gas with gamma = 2,
P = rho e, initial e = rho/2; particle mass m = 1; Lucy range h = 6.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from expansion.core.errors import InputError

H = 6.0      # Lucy smoothing range (docs/physics.md section 1)
GAMMA = 2.0  # ideal-gas exponent: P = (GAMMA - 1) rho e = rho e (docs/physics.md section 1)
PROBLEMS = ("sinusoid", "free-expansion")


def pressure(rho, e):
    """Equation of state P = (gamma - 1) rho e; with gamma = 2, P = rho e (docs/physics.md 1)."""
    return (GAMMA - 1.0) * rho * e


def sound_speed(e):
    """Adiabatic sound speed c = sqrt(gamma (gamma - 1) e) = sqrt(2 e); negative e gives 0."""
    return np.sqrt(GAMMA * (GAMMA - 1.0) * np.maximum(e, 0.0))


@dataclass(frozen=True)
class Problem:
    """Physics and initial condition.

    Parameters
    ----------
    n : int
        Particles per side (N = n^2) or grid zones per side.
    name : {"sinusoid", "free-expansion"}
        ``sinusoid``: rho = f(x) f(y), f = [1 + a cos(kx)] / (1 + a)
        (docs/physics.md section 2). ``free-expansion``: uniform rho0 = 1 in the central
        square of side L/2, vacuum elsewhere (docs/physics.md section 6).
    amplitude : float
        The ``a`` of f; 0.9 in the paper (361-fold density contrast).
    h : float
        Lucy smoothing range, 6 in the paper.
    jitter : float
        Random displacement of every lattice point / mesh node, as a fraction
        of the local spacing in each direction (0: none; stress tests).
    seed : int
        Seed of the jitter.
    """

    n: int
    name: str = "sinusoid"
    amplitude: float = 0.9
    h: float = H
    jitter: float = 0.0
    seed: int = 0

    def __post_init__(self):
        if self.name not in PROBLEMS:
            raise InputError(f"unknown problem {self.name!r}; choose from {', '.join(PROBLEMS)}")
        if not isinstance(self.n, int) or self.n < 4:
            raise InputError(f"n must be an integer >= 4, got {self.n!r}")
        if not 0.0 <= self.amplitude < 1.0:
            raise InputError(f"amplitude must lie in [0, 1), got {self.amplitude!r}")
        if not self.h > 0:
            raise InputError(f"h must be positive, got {self.h!r}")
        if not 0.0 <= self.jitter < 0.5:
            raise InputError(f"jitter must lie in [0, 0.5), got {self.jitter!r}")

    # -- sizes -------------------------------------------------------------
    @property
    def N(self) -> int:
        """Number of particles (or zones), n^2."""
        return self.n * self.n

    def box(self, layout: str) -> float:
        """Cell side L for ``layout`` = "particles" or "grid".

        sinusoid: particles of unit mass at mean density 1/(1+a)^2 give
        L = (1+a) n (= 1.9 n); grids have unit spacing, L = n (docs/physics.md 2).
        free-expansion: particles, a unit lattice filling the central half,
        L = 2 n; grids, unit zones, L = n (the gas fills n/2 x n/2 of them).
        """
        if layout not in ("particles", "grid"):
            raise InputError(f"layout must be 'particles' or 'grid', got {layout!r}")
        if self.name == "free-expansion":
            return 2.0 * self.n if layout == "particles" else float(self.n)
        return (1.0 + self.amplitude) * self.n if layout == "particles" else float(self.n)

    def mass(self, layout: str) -> float:
        """Total mass M: N for particles (mass 1 each); for a grid of unit zones
        the integral of rho, n^2 / (1+a)^2 (sinusoid) or (L/2)^2 (free expansion)."""
        if layout == "particles":
            return float(self.N)
        L = self.box("grid")
        return (L / 2.0) ** 2 if self.name == "free-expansion" else self.N / (1.0 + self.amplitude) ** 2

    # -- continuum fields ----------------------------------------------------
    def f(self, x: np.ndarray, L: float) -> np.ndarray:
        """f(x) = [1 + a cos(2 pi x / L)] / (1 + a), so f(0) = 1."""
        return (1.0 + self.amplitude * np.cos(2.0 * math.pi * x / L)) / (1.0 + self.amplitude)

    def density(self, x: np.ndarray, y: np.ndarray, L: float) -> np.ndarray:
        """Initial density rho(x, y), shapes broadcast."""
        if self.name == "free-expansion":
            inside = (np.abs(x) < L / 4) & (np.abs(y) < L / 4)
            return inside.astype(float)
        return self.f(x, L) * self.f(y, L)

    def E0_per_mass(self) -> float:
        """Continuum initial internal energy per unit mass, E0 / M.

        E0 = integral rho^2/2 dA with e = rho/2. For the sinusoid,
        integral f^2 dx = L (1 + a^2/2) / (1+a)^2 and M = L^2 / (1+a)^2, so
        E0/M = (1 + a^2/2)^2 / (2 (1+a)^2) = 0.27341 for a = 0.9 (docs/physics.md 2).
        Free expansion: rho = 1, E0/M = 1/2.
        """
        if self.name == "free-expansion":
            return 0.5
        a = self.amplitude
        return (1.0 + a * a / 2.0) ** 2 / (2.0 * (1.0 + a) ** 2)

    # -- discretisations -----------------------------------------------------
    def mapped_coordinates(self, m: int, L: float, offset: float = 0.5) -> np.ndarray:
        """The equal-mass 1-D map: x_a solves F(x_a) = (a + offset) L/m - L/2.

        F(x) = x + a sin(kx)/k is (1+a) times the cumulative of f, so equal
        steps in F hold equal mass (docs/physics.md 2, the paper's Fig. 3). F' >= 1-a
        > 0, so Newton's iteration from x = s converges monotonically; it is
        run to round-off. Shape (m,).
        """
        a = self.amplitude
        k = 2.0 * math.pi / L
        s = (np.arange(m) + offset) * L / m - L / 2.0
        x = s.copy()
        for _ in range(100):
            F = x + a * np.sin(k * x) / k - s
            x_new = x - F / (1.0 + a * np.cos(k * x))
            if np.max(np.abs(x_new - x)) < 1e-14 * L:
                x = x_new
                break
            x = x_new
        return x

    def lattice(self) -> tuple[np.ndarray, float]:
        """Particle positions, shape (N, 2), and the box side L.

        sinusoid: the mapped n x n lattice (every particle mass 1).
        free-expansion: a unit square lattice of n x n in the central square.
        Positions lie in [-L/2, L/2).
        """
        L = self.box("particles")
        if self.name == "free-expansion":
            q = (np.arange(self.n) + 0.5) - self.n / 2.0
        else:
            q = self.mapped_coordinates(self.n, L)
        X, Y = np.meshgrid(q, q, indexing="ij")
        return self.jittered(np.column_stack([X.ravel(), Y.ravel()]), q, L), L

    def jittered(self, x: np.ndarray, q: np.ndarray, L: float) -> np.ndarray:
        """x displaced by jitter x the local 1-D spacings of q (uniform in +-jitter)."""
        if self.jitter == 0:
            return x
        gap = np.diff(np.append(q, q[0] + L))
        spacing = np.minimum(gap, np.roll(gap, 1))   # the nearer neighbour of each coordinate
        idx = np.searchsorted(q, x, side="left").clip(0, len(q) - 1)
        rng = np.random.default_rng(self.seed)
        return x + self.jitter * spacing[idx] * rng.uniform(-1, 1, size=x.shape)

    def grid_points(self, staggered: bool = False) -> tuple[np.ndarray, float]:
        """1-D coordinates of a uniform unit grid, shape (n,), and L = n.

        ``staggered=False``: the grid points -L/2 + i; ``True``: the zone
        centres -L/2 + i + 1/2.
        """
        L = self.box("grid")
        return np.arange(self.n) - L / 2.0 + (0.5 if staggered else 0.0), L

    def mapped_mesh(self) -> tuple[np.ndarray, float]:
        """Lagrangian node coordinates (1-D, shape (n,)) with equal-mass zones.

        Node a sits at F(x_a) = a L/n - L/2, so each zone between nodes a and
        a+1 holds mass (L/n)^2 / (1+a)^2 = 1/3.61 for a unit grid.
        """
        L = self.box("grid")
        if self.name == "free-expansion":  # uniform gas: a uniform mesh; zone masses follow rho
            return np.arange(self.n) * (L / self.n) - L / 2.0, L
        return self.mapped_coordinates(self.n, L, offset=0.0), L
