"""Ijspeert's CPG (paper Eq. 1) and the wire coupling (Eq. 2-3), in SymPy.

Oscillators i = 1, 2 with state (xi_i, chi_i, dchi_i):

    dxi_i/dt   = 2 pi nu_i + sum_{j != i} chi_i delta_ij sin(xi_j - xi_i - mu_ij)
    d2chi_i/dt2 = alpha (alpha/4 (gamma_i - chi_i) - dchi_i/dt)
    A_i        = chi_i cos(xi_i - lag_i) + b_i        (lag_i from effects; 0 in the paper)
    dA_i/dt    = dchi_i c - chi_i s dxi_i
    d2A_i/dt2  = ddchi_i c - 2 dchi_i s dxi_i - chi_i c dxi_i^2 - chi_i s ddxi_i
                 (c, s = cos, sin of xi_i - lag_i; ddxi_i by the chain rule of dxi_i)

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
    definitions: tuple[tuple[sp.Symbol, sp.Expr], ...]  # named CPG rates used by ``reel``


def cpg(state: dict[str, sp.Symbol], p: dict[str, sp.Symbol], lags: tuple[sp.Expr, sp.Expr]) -> CpgTerms:
    """Right-hand side and reel angles (with two time derivatives) of the 2-oscillator CPG."""
    xi = (state["xi1"], state["xi2"])
    chi = (state["chi1"], state["chi2"])
    dchi = (state["dchi1"], state["dchi2"])
    nu = (p["nu1"], p["nu2"])
    delta = ((0, p["delta12"]), (p["delta21"], 0))
    mu = ((0, p["mu12"]), (p["mu21"], 0))
    gamma, b, alpha = (p["gamma1"], p["gamma2"]), (p["b1"], p["b2"]), p["alpha"]

    dxi = tuple(
        2 * sp.pi * nu[i] + sum(chi[i] * delta[i][j] * sp.sin(xi[j] - xi[i] - mu[i][j]) for j in range(2) if j != i)
        for i in range(2)
    )
    ddchi = tuple(alpha * (alpha / 4 * (gamma[i] - chi[i]) - dchi[i]) for i in range(2))
    rhs = dxi + dchi + ddchi
    order = xi + chi + dchi

    # Name the phase rates and amplitude accelerations so that the reel-angle derivatives
    # reuse them instead of expanding the right-hand side into every term.
    rate_syms = tuple(sp.Symbol(f"cpg_dxi{i + 1}") for i in range(2))
    acc_syms = tuple(sp.Symbol(f"cpg_ddchi{i + 1}") for i in range(2))
    rates = dict(zip(order, rate_syms + dchi + acc_syms))
    ddxi = tuple(sp.Add(*[sp.diff(dxi[i], s) * rates[s] for s in order]) for i in range(2))
    ddxi_syms = tuple(sp.Symbol(f"cpg_ddxi{i + 1}") for i in range(2))
    definitions = list(zip(rate_syms, dxi)) + list(zip(acc_syms, ddchi)) + list(zip(ddxi_syms, ddxi))

    reel = []
    for i in range(2):
        phase = xi[i] - lags[i]
        c, s = sp.cos(phase), sp.sin(phase)
        w, dw = rate_syms[i], ddxi_syms[i]
        a = chi[i] * c + b[i]
        da = dchi[i] * c - chi[i] * s * w
        dda = acc_syms[i] * c - 2 * dchi[i] * s * w - chi[i] * c * w**2 - chi[i] * s * dw
        reel.append((a, da, dda))
    return CpgTerms(rhs, tuple(reel), tuple(definitions))


def wire_angles(reel: tuple[tuple[sp.Expr, ...], ...], p: dict[str, sp.Symbol]) -> dict[str, tuple[sp.Expr, ...]]:
    """Arc central angles (and their two rates) from the reel angles: Eq. 3."""
    beta1 = tuple(p["k1"] * a for a in reel[0])
    beta2 = tuple(p["k2"] * a2 - b1 for a2, b1 in zip(reel[1], beta1))
    return {"beta1": beta1, "beta2": beta2}
