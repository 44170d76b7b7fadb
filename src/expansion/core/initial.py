"""Initial states: density, velocity and internal energy as fields, and how each discretisation
starts from them (docs/physics.md 2, 6 and 8).

A scene's problem is one of these states; every method starts from the state through the same few
calls (:class:`expansion.core.problem.Problem` hands them on), so a new scene is a new state here,
not new code in every method:

* fields: :meth:`InitialState.density` (rho), :meth:`InitialState.velocity` (zero in every state
  here) and the specific internal energy e = rho/2 (the cold isentrope: P = rho e = rho^2/2, c^2 =
  rho; :meth:`InitialState.specific_energy`);
* grids: :meth:`InitialState.cell_averages`, the exact averages of rho and rho e over the unit
  cells (fv), or the fields sampled at points (Euler: "fields sampled from the formula");
  :meth:`InitialState.mesh`, a Lagrangian mesh and its zone masses;
* particles: :meth:`InitialState.lattice`, unit masses on a lattice whose spacing follows the
  density, spacing 1 where rho = 1.

The densities here are separable, rho(x, y) = f(x) g(y), so a cell average is the product of two
1-D averages; each 1-D factor (:class:`Cosine`, :class:`TopHat`, :class:`Flat`) knows its own
exact average. At a jump a factor takes the mean of its two sides (a node sitting on the jump gets
the mean density, the density its four zones average to). Coordinates: x the first array axis, y
the second, the periodic box [-L/2, L/2)^2.
"""
from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np

from expansion.core import riemann

GAMMA = 2.0  # ideal-gas exponent: P = (GAMMA - 1) rho e = rho e (docs/physics.md section 1)


# -- 1-D factors ---------------------------------------------------------------------------------

@dataclass(frozen=True)
class Cosine:
    """f(x) = [1 + a cos(2 pi x / L)] / (1 + a): 1 at the centre, (1 - a)/(1 + a) at the edges."""

    a: float

    def __call__(self, x, L):
        return (1.0 + self.a * np.cos(2.0 * math.pi * x / L)) / (1.0 + self.a)

    def mean(self, lo, hi, L, power: int = 1):
        """The exact average of f^power over [lo, hi] (power 1 or 2)."""
        a, k = self.a, 2.0 * math.pi / L
        if power == 1:
            integral = (hi - lo) + a * (np.sin(k * hi) - np.sin(k * lo)) / k
        else:
            prim = lambda y: y + 2 * a * np.sin(k * y) / k + a * a * (y / 2 + np.sin(2 * k * y) / (4 * k))   # noqa: E731
            integral = prim(hi) - prim(lo)
        return integral / (hi - lo) / (1.0 + a) ** power


@dataclass(frozen=True)
class TopHat:
    """f(x) = inside for |x| < L/4, outside beyond (periodic), their mean at |x| = L/4."""

    inside: float
    outside: float

    def __call__(self, x, L):
        ax = np.abs(x)
        return np.where(ax < L / 4, self.inside, np.where(ax > L / 4, self.outside, 0.5 * (self.inside + self.outside)))

    def mean(self, lo, hi, L, power: int = 1):
        """The exact average of f^power over [lo, hi] (inside -L/2 <= lo < hi <= L/2): the overlap of
        the cell with the central slab [-L/4, L/4]."""
        inside = np.clip(np.minimum(hi, L / 4) - np.maximum(lo, -L / 4), 0.0, None) / (hi - lo)
        return inside * self.inside ** power + (1.0 - inside) * self.outside ** power


@dataclass(frozen=True)
class Flat:
    """f = 1."""

    def __call__(self, x, L):
        return np.ones_like(np.asarray(x, dtype=float))

    def mean(self, lo, hi, L, power: int = 1):
        return np.ones_like(np.asarray(lo, dtype=float))


# -- the states --------------------------------------------------------------------------------

class InitialState:
    """rho = fx(x) fy(y), at rest, e = rho/2. Subclasses set ``name``, the factors and the layouts."""

    name: str = ""
    vacuum: bool = False            # holds empty space (a grid method fills it with a floor gas)
    fx = fy = Flat()

    # -- fields --------------------------------------------------------------------------------
    def density(self, x, y, L):
        """rho(x, y), shapes broadcast."""
        return self.fx(x, L) * self.fy(y, L)

    def specific_energy(self, x, y, L):
        """e = rho/2 (docs/physics.md 2 and 8: the cold isentrope, P = rho^2/2)."""
        return 0.5 * self.density(x, y, L)

    def velocity(self, x, y, L):
        """(vx, vy): every state here starts at rest."""
        z = np.zeros(np.broadcast(np.asarray(x, dtype=float), np.asarray(y, dtype=float)).shape)
        return z, z.copy()

    def cell_averages(self, centres: np.ndarray, L: float, width: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
        """(rho, rho e) averaged exactly over the cells of side ``width`` centred at ``centres`` (1-D,
        the same along x and y): products of the factors' 1-D averages; rho e = rho^2/2 averages
        as <fx^2> <fy^2> / 2."""
        lo, hi = centres - 0.5 * width, centres + 0.5 * width
        rho = np.outer(self.fx.mean(lo, hi, L, 1), self.fy.mean(lo, hi, L, 1))
        rho_e = 0.5 * np.outer(self.fx.mean(lo, hi, L, 2), self.fy.mean(lo, hi, L, 2))
        return rho, rho_e

    # -- sizes ---------------------------------------------------------------------------------
    def box(self, layout: str, n: int) -> float:
        """The box side L: the unit grid L = n by default."""
        return float(n)

    def mass(self, layout: str, n: int) -> float:
        """The total mass M: N = n^2 unit particles, or the integral of rho over the unit grid."""
        if layout == "particles":
            return float(self.particles(n))
        L = self.box("grid", n)
        return float(L * L * self.fx.mean(-L / 2, L / 2, L) * self.fy.mean(-L / 2, L / 2, L))

    def particles(self, n: int) -> int:
        return n * n

    def E0_per_mass(self) -> float:
        """The continuum's initial internal energy per unit mass, integral rho^2/2 / integral rho."""
        L = 1.0
        f1 = self.fx.mean(-L / 2, L / 2, L) * self.fy.mean(-L / 2, L / 2, L)
        f2 = self.fx.mean(-L / 2, L / 2, L, 2) * self.fy.mean(-L / 2, L / 2, L, 2)
        return float(0.5 * f2 / f1)

    # -- discretisations -------------------------------------------------------------------------
    def lattice(self, n: int) -> tuple[np.ndarray, np.ndarray, float]:
        """(positions (N, 2), the 1-D lattice coordinates for the jitter's spacing, L)."""
        raise NotImplementedError

    def mesh_nodes(self, n: int, L: float) -> np.ndarray:
        """The Lagrangian mesh's 1-D node coordinates (n,): a uniform unit mesh, -L/2 + i."""
        return np.arange(n) * (L / n) - L / 2.0

    def equal_mass_mesh(self) -> bool:
        """Whether :meth:`mesh_nodes` holds equal masses in every zone (then they are exact)."""
        return False

    # -- an exact answer, where the state has one ------------------------------------------------
    exact_until_tau: float = 0.0    # the exact solution holds for t < this (in tau = L); 0: none

    def exact(self, x, t: float, L: float):
        """(rho, u, P) of the exact solution at points x (its fields vary along x only) at time t."""
        raise NotImplementedError

    def exact_K(self, t, L: float):
        """The exact hydrodynamic kinetic energy of the box at time(s) t."""
        raise NotImplementedError


class Sinusoid(InitialState):
    """rho = f(x) f(y), f = [1 + a cos kx]/(1 + a) (docs/physics.md 2); the mapped lattice and mesh."""

    name = "sinusoid"

    def __init__(self, amplitude: float = 0.9):
        self.a = amplitude
        self.fx = self.fy = Cosine(amplitude)

    def box(self, layout, n):
        """Particles of unit mass at mean density 1/(1+a)^2: L = (1+a) n (= 1.9 n); grids L = n."""
        return (1.0 + self.a) * n if layout == "particles" else float(n)

    def mass(self, layout, n):
        return float(n * n) if layout == "particles" else n * n / (1.0 + self.a) ** 2

    def E0_per_mass(self) -> float:
        """E0/M = (1 + a^2/2)^2 / (2 (1+a)^2) = 0.27341 for a = 0.9 (docs/physics.md 2)."""
        a = self.a
        return (1.0 + a * a / 2.0) ** 2 / (2.0 * (1.0 + a) ** 2)

    def mapped_coordinates(self, m: int, L: float, offset: float = 0.5) -> np.ndarray:
        """The equal-mass 1-D map: x_a solves F(x_a) = (a + offset) L/m - L/2.

        F(x) = x + a sin(kx)/k is (1+a) times the cumulative of f, so equal steps in F hold equal
        mass (docs/physics.md 2, the paper's Fig. 3). F' >= 1-a > 0, so Newton's iteration from
        x = s converges monotonically; it is run to round-off. Shape (m,).
        """
        a = self.a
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

    def lattice(self, n):
        L = self.box("particles", n)
        q = self.mapped_coordinates(n, L)
        X, Y = np.meshgrid(q, q, indexing="ij")
        return np.column_stack([X.ravel(), Y.ravel()]), q, L

    def mesh_nodes(self, n, L):
        """Node a at F(x_a) = a L/n - L/2: each zone holds (L/n)^2/(1+a)^2 = 1/3.61 on a unit grid."""
        return self.mapped_coordinates(n, L, offset=0.0)

    def equal_mass_mesh(self) -> bool:
        return True


class FreeExpansion(InitialState):
    """rho0 = 1 in the central square of side L/2, vacuum elsewhere (docs/physics.md 6)."""

    name = "free-expansion"
    vacuum = True
    fx = fy = TopHat(1.0, 0.0)

    @staticmethod
    @functools.lru_cache(maxsize=1)
    def face() -> riemann.Solution:
        """Each face of the square early on, away from the corners: the gas (rho 1, P 1/2, c0 = 1) at
        rest against vacuum, a rarefaction whose front runs at 2 c0 / (gamma - 1) = 2 c0."""
        return riemann.solve(riemann.State(1.0, 0.0, 0.5), riemann.State(0.0, 0.0, 0.0), GAMMA)

    def front_xi(self, threshold: float) -> float:
        """x/t (from the face) where the face's exact rarefaction has density ``threshold`` (of rho0 =
        1): 1.7 for 0.01 (rho = (2 - xi)^2 / 9 for gamma = 2); bisection on the exact profile."""
        sol = self.face()
        lo, hi = sol.speeds["left_head_speed"], sol.speeds["front_speed"]
        for _ in range(200):
            mid = 0.5 * (lo + hi)
            if riemann.sample(sol, np.array([mid]))[0][0] > threshold:
                lo = mid
            else:
                hi = mid
        return 0.5 * (lo + hi)

    @property
    def face_until_tau(self) -> float:
        """The face's 1-D solution holds on the centre line until its front reaches the box's edge,
        L/4 at 2 c0: t = L/8 (the corners' waves reach the centre line later, at L/4)."""
        return 0.125

    def box(self, layout, n):
        """Particles: a unit lattice of n x n filling the central half, L = 2 n; grids L = n (the gas
        fills n/2 x n/2 unit zones)."""
        return 2.0 * n if layout == "particles" else float(n)

    def lattice(self, n):
        L = self.box("particles", n)
        q = (np.arange(n) + 0.5) - n / 2.0
        X, Y = np.meshgrid(q, q, indexing="ij")
        return np.column_stack([X.ravel(), Y.ravel()]), q, L


class DoubleShockTube(InitialState):
    """rho = 1 for |x| < L/4 and 1/4 elsewhere, at rest, e = rho/2 (docs/physics.md 8): two Riemann
    problems, at x = +-L/4, mirror images of each other."""

    name = "riemann"
    fx, fy = TopHat(1.0, 0.25), Flat()
    LIGHT = 0.25

    @staticmethod
    @functools.lru_cache(maxsize=1)
    def solution() -> riemann.Solution:
        """The interface at x = +L/4: the dense gas (rho 1, P 1/2, c 1) on its left, the light (rho 1/4,
        P 1/32, c 1/2) on its right, both at rest (units rho_L = 1, c_L = 1)."""
        return riemann.solve(riemann.State(1.0, 0.0, 0.5), riemann.State(0.25, 0.0, 0.03125), GAMMA)

    @property
    def exact_until_tau(self) -> float:
        """The waves of the two interfaces first meet at t = L/4 over the fastest of the rarefaction
        head's speed c_L = 1 and the shock's (1.0029): t = 0.2493 L."""
        sol = self.solution()
        fastest = max(abs(v) for k, v in sol.speeds.items() if k.endswith(("head_speed", "shock_speed")))
        return 0.25 / fastest

    def exact(self, x, t, L):
        """Two copies of the self-similar solution: for x >= 0 the interface at +L/4 at xi = (x - L/4)/t,
        for x < 0 its mirror image (xi = (-x - L/4)/t, u reversed); valid for t < exact_until_tau L."""
        x = np.asarray(x, dtype=float)
        if t <= 0:
            rho = self.density(x, 0.0, L)
            return rho, np.zeros_like(rho), 0.5 * rho * rho
        right = x >= 0
        xi = np.where(right, x - L / 4, -x - L / 4) / t
        rho, u, p = riemann.sample(self.solution(), xi)
        return rho, np.where(right, u, -u), p

    def exact_K(self, t, L):
        """K(t) = 2 L t k: two interfaces, L long, each adding k = the integral of rho u^2/2 over x/t
        (:func:`expansion.core.riemann.kinetic_energy_rate`) per unit time and length."""
        return 2.0 * L * np.asarray(t, dtype=float) * riemann.kinetic_energy_rate(self.solution())

    def box(self, layout, n):
        """Grids: L = n. Particles: spacing 1 in the dense slab and 2 in the light one, N = 5 L^2/8
        about n^2, with L a multiple of 4 (whole columns of either spacing in each slab, whole rows
        of spacing 2): L = 4 round(n sqrt(8/5) / 4)."""
        if layout != "particles":
            return float(n)
        return 4.0 * max(1, round(n * math.sqrt(8.0 / 5.0) / 4.0))

    def particles(self, n):
        L = self.box("particles", n)
        return int(round(L * L / 2 + (L / 2) * (L / 2) / 2))

    def lattice(self, n):
        """Square lattices: spacing 1 in the dense slab (columns at -L/4 + 1/2 + i), spacing 2 in the
        light one (columns at L/4 + 1 + 2 i, wrapped into the box): every particle mass 1, so the
        densities are 1 and 1/4, and the columns either side of an interface sit half a spacing
        from it."""
        L = self.box("particles", n)
        m = int(L)
        dense_x = -L / 4 + 0.5 + np.arange(m // 2)
        light_x = L / 4 + 1.0 + 2.0 * np.arange(m // 4)
        light_x = light_x - L * (light_x >= L / 2)
        dense = np.stack(np.meshgrid(dense_x, -L / 2 + 0.5 + np.arange(m), indexing="ij"), axis=-1).reshape(-1, 2)
        light = np.stack(np.meshgrid(light_x, -L / 2 + 1.0 + 2.0 * np.arange(m // 2), indexing="ij"),
                         axis=-1).reshape(-1, 2)
        x = np.concatenate([dense, light])
        return x, np.sort(np.concatenate([dense_x, light_x])), L


STATES = {s.name: s for s in (Sinusoid, FreeExpansion, DoubleShockTube)}
