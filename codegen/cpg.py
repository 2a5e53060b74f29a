"""Ijspeert's CPG (paper Eq. 1) and the wire coupling (Eq. 2-3), in SymPy.

Oscillators i = 1, 2 with state (xi_i, chi_i, dchi_i):

    dxi_i/dt   = 2 pi nu_i + sum_{j != i} chi_i delta_ij sin(xi_j - xi_i - mu_ij)
    d2chi_i/dt2 = alpha (alpha/4 (gamma_i - chi_i) - dchi_i/dt)
    A_i        = chi_i cos(xi_i - lag_i) + b_i        (lag_i from effects; 0 in the paper)

The reels turn by A_i; the wires bend the arcs by beta_1 = k1 A_1 and
beta_2 = k2 A_2 - beta_1. The rates and accelerations of A_i follow exactly by
the chain rule through this right-hand side (no finite differences).
"""

from __future__ import annotations

from dataclasses import dataclass

import sympy as sp


@dataclass(frozen=True)
class CpgTerms:
    rhs: tuple[sp.Expr, ...]  # d/dt of (xi1, xi2, chi1, chi2, dchi1, dchi2)
    reel: tuple[tuple[sp.Expr, sp.Expr, sp.Expr], ...]  # (A_i, dA_i, ddA_i)


def cpg(state: dict[str, sp.Symbol], p: dict[str, sp.Symbol],
        lags: tuple[sp.Expr, sp.Expr]) -> CpgTerms:
    """Right-hand side and reel angles (with two time derivatives) of the 2-oscillator CPG."""
    xi = (state["xi1"], state["xi2"])
    chi = (state["chi1"], state["chi2"])
    dchi = (state["dchi1"], state["dchi2"])
    nu = (p["nu1"], p["nu2"])
    delta = ((0, p["delta12"]), (p["delta21"], 0))
    mu = ((0, p["mu12"]), (p["mu21"], 0))
    gamma, b, alpha = (p["gamma1"], p["gamma2"]), (p["b1"], p["b2"]), p["alpha"]

    dxi = tuple(
        2 * sp.pi * nu[i]
        + sum(chi[i] * delta[i][j] * sp.sin(xi[j] - xi[i] - mu[i][j]) for j in range(2) if j != i)
        for i in range(2)
    )
    ddchi = tuple(alpha * (alpha / 4 * (gamma[i] - chi[i]) - dchi[i]) for i in range(2))
    rhs = dxi + dchi + ddchi
    order = xi + chi + dchi

    def dt(expr: sp.Expr) -> sp.Expr:
        return sp.Add(*[sp.diff(expr, s) * f for s, f in zip(order, rhs)])

    reel = []
    for i in range(2):
        a = chi[i] * sp.cos(xi[i] - lags[i]) + b[i]
        da = dt(a)
        reel.append((a, da, dt(da)))
    return CpgTerms(rhs, tuple(reel))


def wire_angles(reel: tuple[tuple[sp.Expr, ...], ...], p: dict[str, sp.Symbol]) -> dict[str, tuple[sp.Expr, ...]]:
    """Arc central angles (and their two rates) from the reel angles: Eq. 3."""
    beta1 = tuple(p["k1"] * a for a in reel[0])
    beta2 = tuple(p["k2"] * a2 - b1 for a2, b1 in zip(reel[1], beta1))
    return {"beta1": beta1, "beta2": beta2}
