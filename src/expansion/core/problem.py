"""Problem: the physics and the initial state (docs/physics.md sections 1, 2, 6 and 8).

A :class:`Problem` is frozen: it says *what* is simulated, never *how*. The same Problem feeds
every method; its initial state (:mod:`expansion.core.initial`: the sinusoid of Table I, the free
expansion, the double shock tube) gives the fields and how each discretisation starts from them:
particle methods ask for :meth:`Problem.lattice`, grid methods for :meth:`Problem.grid_points`,
:meth:`Problem.cell_averages` or :meth:`Problem.mesh`.

Conventions (docs/physics.md section 1): two dimensions, periodic square cell of side
L centred on the origin, coordinates in [-L/2, L/2); ideal gas with gamma = 2,
P = rho e, initial e = rho/2; particle mass m = 1; Lucy range h = 6.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from expansion.core.errors import InputError
from expansion.core.initial import GAMMA, STATES, InitialState, Sinusoid
from expansion.core.mesh import Mesh, area_and_gradient

H = 6.0      # Lucy smoothing range (docs/physics.md section 1)
PROBLEMS = tuple(STATES)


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
        Particles per side (N about n^2) or grid zones per side.
    name : {"sinusoid", "free-expansion", "riemann"}
        The initial state (:data:`expansion.core.initial.STATES`). ``sinusoid``: rho = f(x) f(y),
        f = [1 + a cos(kx)] / (1 + a) (docs/physics.md section 2). ``free-expansion``: uniform
        rho0 = 1 in the central square of side L/2, vacuum elsewhere (section 6). ``riemann``: the
        periodic double shock tube, rho = 1 for |x| < L/4 and 1/4 elsewhere (section 8).
    amplitude : float
        The ``a`` of f; 0.9 in the paper (361-fold density contrast). The sinusoid's only.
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

    @property
    def state(self) -> InitialState:
        """The initial state (:mod:`expansion.core.initial`)."""
        return Sinusoid(self.amplitude) if self.name == "sinusoid" else STATES[self.name]()

    @property
    def vacuum(self) -> bool:
        """The state holds empty space: a grid method fills it with its floor gas."""
        return self.state.vacuum

    # -- sizes -------------------------------------------------------------
    @property
    def N(self) -> int:
        """Number of zones, n^2 (and of particles, for every state but the double shock tube's,
        whose lattice holds :meth:`particles`)."""
        return self.n * self.n

    def particles(self) -> int:
        """Particles of the state's lattice (n^2, or about it)."""
        return self.state.particles(self.n)

    def count(self, layout: str) -> int:
        """The particles (``layout`` "particles") or the zones ("grid") a run of this problem holds."""
        return self.particles() if layout == "particles" else self.N

    def box(self, layout: str) -> float:
        """Cell side L for ``layout`` = "particles" or "grid" (the state's:
        sinusoid L = 1.9 n for particles, free expansion 2 n, double shock tube 4 round(n sqrt(8/5)/4);
        grids L = n, unit zones)."""
        if layout not in ("particles", "grid"):
            raise InputError(f"layout must be 'particles' or 'grid', got {layout!r}")
        return self.state.box(layout, self.n)

    def mass(self, layout: str) -> float:
        """Total mass M: the particles (mass 1 each); for a grid of unit zones the integral of rho,
        n^2 / (1+a)^2 (sinusoid), (L/2)^2 (free expansion), 5 n^2 / 8 (double shock tube)."""
        return self.state.mass(layout, self.n)

    # -- continuum fields ----------------------------------------------------
    def f(self, x: np.ndarray, L: float) -> np.ndarray:
        """The sinusoid's f(x) = [1 + a cos(2 pi x / L)] / (1 + a), so f(0) = 1."""
        return Sinusoid(self.amplitude).fx(x, L)

    def density(self, x: np.ndarray, y: np.ndarray, L: float) -> np.ndarray:
        """Initial density rho(x, y), shapes broadcast."""
        return self.state.density(x, y, L)

    def specific_energy(self, x: np.ndarray, y: np.ndarray, L: float) -> np.ndarray:
        """Initial specific internal energy e(x, y) = rho/2."""
        return self.state.specific_energy(x, y, L)

    def velocity(self, x: np.ndarray, y: np.ndarray, L: float) -> tuple[np.ndarray, np.ndarray]:
        """Initial velocity (vx, vy): at rest."""
        return self.state.velocity(x, y, L)

    def E0_per_mass(self) -> float:
        """Continuum initial internal energy per unit mass, E0 / M = integral rho^2/2 / integral rho:
        0.27341 for the sinusoid (docs/physics.md 2), 1/2 for the free expansion, 0.425 for the
        double shock tube."""
        return self.state.E0_per_mass()

    # -- discretisations -----------------------------------------------------
    def mapped_coordinates(self, m: int, L: float, offset: float = 0.5) -> np.ndarray:
        """The sinusoid's equal-mass 1-D map (:meth:`expansion.core.initial.Sinusoid.mapped_coordinates`)."""
        return Sinusoid(self.amplitude).mapped_coordinates(m, L, offset)

    def lattice(self) -> tuple[np.ndarray, float]:
        """Particle positions, shape (N, 2), and the box side L: unit masses on the state's lattice
        (sinusoid: the mapped n x n lattice; free expansion: a unit lattice in the central square;
        double shock tube: spacing 1 and 2 in its slabs), jittered as asked. Positions in [-L/2, L/2)."""
        x, q, L = self.state.lattice(self.n)
        return self.jittered(x, q, L), L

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

    def cell_averages(self, floor: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
        """(rho, rho e) averaged exactly over the n x n unit cells (n, n), the floor gas (density
        ``floor``, e = floor/2) where the state holds less."""
        xc, L = self.grid_points(staggered=True)
        rho, rho_e = self.state.cell_averages(xc, L)
        if floor > 0:
            rho, rho_e = np.maximum(rho, floor), np.maximum(rho_e, 0.5 * floor * floor)
        return rho, rho_e

    def floor_gas(self, floor: float) -> tuple[float, float]:
        """(mass, internal energy) the floor gas adds to the state on the unit grid: the cells' exact
        averages raised to ``floor`` and ``floor^2/2`` (:meth:`cell_averages`), less the state's own."""
        rho, rho_e = self.cell_averages()
        return float(np.sum(np.maximum(rho, floor) - rho)), float(np.sum(np.maximum(rho_e, 0.5 * floor * floor) - rho_e))

    def mapped_mesh(self) -> tuple[np.ndarray, float]:
        """Lagrangian node coordinates (1-D, shape (n,)) and L: the sinusoid's mapped mesh (node a at
        F(x_a) = a L/n - L/2: every zone holds (L/n)^2/(1+a)^2 = 1/3.61), a uniform mesh otherwise."""
        L = self.box("grid")
        return self.state.mesh_nodes(self.n, L), L

    def mesh(self, floor: float = 0.0) -> tuple[np.ndarray, np.ndarray, float]:
        """(nodes (n, n, 2), zone masses (n, n), L) of the Lagrangian mesh, jittered as asked. The
        sinusoid's mapped zones hold equal masses, mass / n^2, exactly. A uniform mesh's zones are
        the unit cells: each holds its exact average density (the floor gas where the state holds
        less); a jittered one, the density at its centre (the mean of its corners) times its area."""
        q, L = self.mapped_mesh()
        X0 = np.stack(np.meshgrid(q, q, indexing="ij"), axis=-1)
        X0 = self.jittered(X0.reshape(-1, 2), q, L).reshape(X0.shape)
        if self.state.equal_mass_mesh():
            return X0, np.full((self.n, self.n), self.mass("grid") / self.N), L
        if self.jitter == 0:
            return X0, self.cell_averages(floor)[0], L
        C = Mesh(self.n, L).corners(X0)
        A, _ = area_and_gradient(C)
        c = C.mean(axis=0)
        return X0, np.maximum(self.density(c[..., 0], c[..., 1], L), floor) * A, L
