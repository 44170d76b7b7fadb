"""The exact Riemann problem of the ideal gas (Toro, *Riemann Solvers and Numerical Methods for
Fluid Dynamics*, 3rd ed., ch. 4), the answer the double shock tube is scored against
(docs/physics.md 8).

Two states (rho, u, p) meet at x = 0 at t = 0. The star pressure p* is the root of
f(p) = f_L(p) + f_R(p) + (u_R - u_L) (Toro eq. 4.5), with, for each side K,

    f_K = (p - p_K) sqrt(A_K / (p + B_K)),  A_K = 2 / ((gamma+1) rho_K), B_K = (gamma-1)/(gamma+1) p_K   (shock, p > p_K)
    f_K = 2 c_K / (gamma-1) ((p / p_K)^((gamma-1)/(2 gamma)) - 1)                                     (rarefaction)

found by Newton's iteration from the two-rarefaction guess (4.46) to a relative change of 1e-14;
u* = (u_L + u_R)/2 + (f_R - f_L)/2 (4.9). :func:`sample` gives (rho, u, p) at any x/t (Toro 4.5),
rarefaction fans included; a state of zero density on one side is vacuum, into which the other
side's rarefaction runs with its front at u_K -+ 2 c_K / (gamma - 1) (Toro 4.6). Tested on Toro's
five test cases (Table 4.3) and against his vacuum solution.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class State:
    """A uniform gas state: density, velocity, pressure."""

    rho: float
    u: float
    p: float

    def c(self, gamma: float) -> float:
        return math.sqrt(gamma * self.p / self.rho) if self.rho > 0 else 0.0


@dataclass(frozen=True)
class Solution:
    """The star region and the waves of one Riemann problem (speeds in x/t)."""

    left: State
    right: State
    gamma: float
    p_star: float
    u_star: float
    rho_star_left: float
    rho_star_right: float
    left_wave: str            # "shock" or "rarefaction" (or "vacuum": no star state)
    right_wave: str
    speeds: dict              # head and tail of each rarefaction, the speed of each shock, the contact

    def as_dict(self) -> dict:
        return dict(p_star=self.p_star, u_star=self.u_star, rho_star_left=self.rho_star_left,
                    rho_star_right=self.rho_star_right, left_wave=self.left_wave, right_wave=self.right_wave,
                    **self.speeds, gamma=self.gamma, left=vars(self.left), right=vars(self.right))


def _f(p, s: State, g: float):
    """(f_K(p), f_K'(p)) of side state s (Toro 4.6, 4.7, 4.37)."""
    c = s.c(g)
    if p > s.p:   # shock
        A, B = 2.0 / ((g + 1.0) * s.rho), (g - 1.0) / (g + 1.0) * s.p
        q = math.sqrt(A / (p + B))
        return (p - s.p) * q, q * (1.0 - 0.5 * (p - s.p) / (B + p))
    r = (p / s.p) ** ((g - 1.0) / (2.0 * g))
    return 2.0 * c / (g - 1.0) * (r - 1.0), 1.0 / (s.rho * c) * (p / s.p) ** (-(g + 1.0) / (2.0 * g))


def solve(left: State, right: State, gamma: float = 2.0) -> Solution:
    """The exact solution's star state and wave speeds (Toro ch. 4; module docstring)."""
    g = gamma
    if left.rho <= 0 or right.rho <= 0:
        return _vacuum(left, right, g)
    cl, cr = left.c(g), right.c(g)
    du = right.u - left.u
    if 2.0 * (cl + cr) / (g - 1.0) <= du:
        raise ValueError("the two states generate vacuum (Toro 4.40): no star state")
    z = (g - 1.0) / (2.0 * g)
    p = ((cl + cr - 0.5 * (g - 1.0) * du) / (cl / left.p ** z + cr / right.p ** z)) ** (1.0 / z)   # two rarefactions
    p = max(p, 1e-12 * min(left.p, right.p))
    for _ in range(100):
        fl, dl = _f(p, left, g)
        fr, dr = _f(p, right, g)
        step = (fl + fr + du) / (dl + dr)
        p_new = max(p - step, 1e-14 * p)
        if abs(p_new - p) <= 1e-14 * 0.5 * (p_new + p):
            p = p_new
            break
        p = p_new
    fl, _ = _f(p, left, g)
    fr, _ = _f(p, right, g)
    u = 0.5 * (left.u + right.u) + 0.5 * (fr - fl)
    speeds = {"contact_speed": u}
    rho_l, kind_l = _star_density(p, left, g, speeds, "left", u)
    rho_r, kind_r = _star_density(p, right, g, speeds, "right", u)
    if kind_r == "shock":
        speeds["shock_speed"] = speeds["right_shock_speed"]
    elif kind_l == "shock":
        speeds["shock_speed"] = speeds["left_shock_speed"]
    return Solution(left, right, g, p, u, rho_l, rho_r, kind_l, kind_r, speeds)


def _star_density(p: float, s: State, g: float, speeds: dict, side: str, u_star: float):
    """The star density on one side (Toro 4.50, 4.53, 4.57, 4.60) and its wave's speeds."""
    sign = -1.0 if side == "left" else 1.0
    c = s.c(g)
    if p > s.p:
        ratio = p / s.p
        gm = (g - 1.0) / (g + 1.0)
        rho = s.rho * (ratio + gm) / (gm * ratio + 1.0)
        speeds[f"{side}_shock_speed"] = s.u + sign * c * math.sqrt((g + 1.0) / (2.0 * g) * ratio + (g - 1.0) / (2.0 * g))
        return rho, "shock"
    rho = s.rho * (p / s.p) ** (1.0 / g)
    c_star = c * (p / s.p) ** ((g - 1.0) / (2.0 * g))
    speeds[f"{side}_head_speed"] = s.u + sign * c
    speeds[f"{side}_tail_speed"] = u_star + sign * c_star
    return rho, "rarefaction"


def _vacuum(left: State, right: State, g: float) -> Solution:
    """One side empty (Toro 4.6): the other's rarefaction runs into it, its front at u_K -+ 2 c_K/(g-1)."""
    if left.rho <= 0 and right.rho <= 0:
        raise ValueError("both states are vacuum")
    speeds = {}
    if right.rho <= 0:
        c = left.c(g)
        speeds.update(left_head_speed=left.u - c, left_tail_speed=left.u + 2.0 * c / (g - 1.0))
        speeds["front_speed"] = speeds["left_tail_speed"]
        return Solution(left, right, g, 0.0, speeds["front_speed"], 0.0, 0.0, "rarefaction", "vacuum", speeds)
    c = right.c(g)
    speeds.update(right_head_speed=right.u + c, right_tail_speed=right.u - 2.0 * c / (g - 1.0))
    speeds["front_speed"] = speeds["right_tail_speed"]
    return Solution(left, right, g, 0.0, speeds["front_speed"], 0.0, 0.0, "vacuum", "rarefaction", speeds)


def sample(sol: Solution, xi) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(rho, u, p) of the exact solution at xi = x/t (an array), Toro 4.5 / 4.6."""
    xi = np.asarray(xi, dtype=float)
    g, L, R = sol.gamma, sol.left, sol.right
    rho, u, p = np.empty_like(xi), np.empty_like(xi), np.empty_like(xi)
    left_side = xi < sol.u_star
    for side, s, mask in (("left", L, left_side), ("right", R, ~left_side)):
        sign = -1.0 if side == "left" else 1.0
        x = xi[mask]
        kind = sol.left_wave if side == "left" else sol.right_wave
        r_, u_, p_ = np.full_like(x, s.rho), np.full_like(x, s.u), np.full_like(x, s.p)
        if kind == "vacuum":
            r_[:], u_[:], p_[:] = 0.0, np.nan, 0.0
        elif kind == "shock":
            star = (sign * x) < sign * sol.speeds[f"{side}_shock_speed"]       # inside the shock
            r_[star] = sol.rho_star_left if side == "left" else sol.rho_star_right
            u_[star], p_[star] = sol.u_star, sol.p_star
        else:
            c = s.c(g)
            head, tail = sol.speeds[f"{side}_head_speed"], sol.speeds[f"{side}_tail_speed"]
            fan = (sign * x > sign * tail) & (sign * x < sign * head)
            star = sign * x <= sign * tail
            if sol.p_star > 0:   # a star state (not a front into vacuum)
                r_[star] = sol.rho_star_left if side == "left" else sol.rho_star_right
                u_[star], p_[star] = sol.u_star, sol.p_star
            else:                # the empty side beyond the front
                r_[star], u_[star], p_[star] = 0.0, np.nan, 0.0
            k = 2.0 / (g + 1.0)
            cf = k * (c - sign * (g - 1.0) / 2.0 * (s.u - x[fan]))   # Toro 4.56 / 4.63
            u_[fan] = k * (-sign * c + (g - 1.0) / 2.0 * s.u + x[fan])
            r_[fan] = s.rho * (cf / c) ** (2.0 / (g - 1.0))
            p_[fan] = s.p * (cf / c) ** (2.0 * g / (g - 1.0))
        rho[mask], u[mask], p[mask] = r_, u_, p_
    return rho, u, p


def kinetic_energy_rate(sol: Solution, points: int = 200_001) -> float:
    """d/dt of the kinetic energy per unit cross-section across the waves: the integral of rho u^2 / 2
    over xi (the solution is self-similar, so the energy grows linearly in t). The midpoint rule on
    a fine grid in each piece between two waves, where the integrand is smooth (every jump falls on
    a piece's end): relative error about 1e-10 with the default points."""
    knots = sorted(v for v in sol.speeds.values() if math.isfinite(v))
    lo, hi = knots[0], knots[-1]
    if hi <= lo:
        return 0.0
    total = 0.0
    cuts = [lo] + [k for k in knots[1:-1] if lo < k < hi] + [hi]
    for a, b in zip(cuts[:-1], cuts[1:]):
        if b <= a:
            continue
        xi = np.linspace(a, b, max(3, points // max(1, len(cuts) - 1)) | 1)
        mid = 0.5 * (xi[1:] + xi[:-1])
        r, u, _ = sample(sol, mid)   # piecewise: sampled inside each interval, off its ends
        f = 0.5 * r * np.where(np.isfinite(u), u, 0.0) ** 2
        total += float(np.sum(f * np.diff(xi)))
    return total
