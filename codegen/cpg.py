"""Ijspeert's CPG (paper Eq. 1), the reels that follow it, and the wire coupling (Eq. 2-3), in SymPy.

Oscillators i = 1, 2 with state (xi_i, chi_i, dchi_i):

    dxi_i/dt    = 2 pi nu_i + sum_{j != i} chi_i delta_ij sin(xi_j - xi_i - mu_ij)
    d2chi_i/dt2 = alpha (alpha/4 (gamma_i - chi_i) - dchi_i/dt)

The CPG commands chi_i cos(xi_i) + b_i; the reel turns by the quasi-steady servo
response to it (effects/base.py), with N_i = P_i + j Q_i the product of the effects'
complex reel gains and L_i the sum of their phase lags (1 and 0 in the paper), each a
function of the parameters and the amplitudes chi only:

    phi_Di = chi_i Re(N_i e^{j psi_i}) + b_i = R_i cos(psi_i) - S_i sin(psi_i) + b_i,
    R_i = P_i chi_i,   S_i = Q_i chi_i,   psi_i = xi_i - L_i.

With D the time derivative along the CPG (D chi_j = dchi_j, D dchi_j = ddchi_j):

    dR_i   = P_i dchi_i + D(P_i) chi_i,   ddR_i = P_i ddchi_i + 2 D(P_i) dchi_i + D2(P_i) chi_i
    (S_i likewise from Q_i),   dpsi_i = dxi_i - D(L_i),   ddpsi_i = ddxi_i - D2(L_i)
    d/dt  R cos(psi) = dR c - R s dpsi
    d2/dt2 R cos(psi) = ddR c - 2 dR s dpsi - R c dpsi^2 - R s ddpsi
    d/dt  S sin(psi) = dS s + S c dpsi
    d2/dt2 S sin(psi) = ddS s + 2 dS c dpsi - S s dpsi^2 + S c ddpsi

(c, s = cos, sin of psi_i; ddxi_i by the chain rule of dxi_i). D(f) = sum_j f_j dchi_j and
D2(f) = sum_jk f_jk dchi_j dchi_k + sum_j f_j ddchi_j, f_j = df/dchi_j: exact, no finite
differences. The wires bend the arcs by beta_1 = k1 phi_D1 and beta_2 = k2 phi_D2 - beta_1.

Why P_i and Q_i are named symbols multiplying each term rather than folded into chi_i:
with every servo effect off they are exactly 1.0 and 0.0 in floating point (and L_i's
terms exactly 0.0), and a product with an exact 1.0 factor, or a sum with an exact 0.0
term, rounds as the product or sum without it. The reel angles, and so the whole model,
are then bit-identical to the model without servo effects (tests/test_golden.py). The
names sort before the CPG's own symbols, so each old term keeps its place in SymPy's
canonical order of a sum (the servo function's CSE, emit.py, then regroups nothing new;
a gain factored out of a sum, G (dchi c - chi s dpsi), lets it, and the last bits move).
L_i is named too: inside the servo function's CSE (emit.py)
the products of two lags (2 pi nu d and another with 2 pi nu) would otherwise share
2 pi nu and be multiplied in another order.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import sympy as sp


@dataclass(frozen=True)
class CpgTerms:
    rhs: tuple[sp.Expr, ...]  # d/dt of (xi1, xi2, chi1, chi2, dchi1, dchi2)
    reel: tuple[tuple[sp.Expr, sp.Expr, sp.Expr], ...]  # (phi_Di, dphi_Di, ddphi_Di)
    definitions: tuple[tuple[sp.Symbol, sp.Expr], ...]  # named CPG rates and reel gains used by ``reel``


def _rate(f: sp.Expr, chi: Sequence[sp.Symbol], dchi: Sequence[sp.Expr]) -> sp.Expr:
    """D(f): the time derivative of f(chi, p) along the CPG."""
    return sp.Add(*[sp.diff(f, c) * d for c, d in zip(chi, dchi)])


def _acceleration(f: sp.Expr, chi: Sequence[sp.Symbol], dchi: Sequence[sp.Expr], ddchi: Sequence[sp.Expr]) -> sp.Expr:
    """D2(f): the second time derivative of f(chi, p) along the CPG."""
    out = [sp.diff(f, c) * a for c, a in zip(chi, ddchi)]
    out += [sp.diff(f, c, e) * dc * de for c, dc in zip(chi, dchi) for e, de in zip(chi, dchi)]
    return sp.Add(*out)


def cpg(
    state: dict[str, sp.Symbol],
    p: dict[str, sp.Symbol],
    lags: tuple[sp.Expr, ...],
    gains: tuple[tuple[sp.Expr, sp.Expr], ...] | None = None,
) -> CpgTerms:
    """Right-hand side and reel angles (with two time derivatives) of the 2-oscillator CPG.

    ``lags`` and ``gains`` (one per oscillator; a gain as (Re, Im), default (1, 0)) shape
    the reels (``loads.gather``).
    """
    xi = (state["xi1"], state["xi2"])
    chi = (state["chi1"], state["chi2"])
    dchi = (state["dchi1"], state["dchi2"])
    nu = (p["nu1"], p["nu2"])
    delta = ((0, p["delta12"]), (p["delta21"], 0))
    mu = ((0, p["mu12"]), (p["mu21"], 0))
    gamma, b, alpha = (p["gamma1"], p["gamma2"]), (p["b1"], p["b2"]), p["alpha"]
    gains = ((sp.Integer(1), sp.Integer(0)),) * 2 if gains is None else gains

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
        in_phase, defs = _named(gains[i][0], f"G_reel{i + 1}", chi, dchi, acc_syms)
        # Where the quadrature gain holds an in-phase one of the parameters alone (x/(1 + x^2)
        # and 1/(1 + x^2)), it multiplies the named value instead of dividing again.
        constant = defs and not gains[i][0].free_symbols & set(chi)
        quad = gains[i][1].subs(gains[i][0], in_phase[0]) if constant else gains[i][1]
        quadrature, more = _named(quad, f"Gq_reel{i + 1}", chi, dchi, acc_syms)
        definitions += defs + more
        lag = lags[i]
        if lag != 0:  # named, so that no later CSE regroups its products with others' (see the module doc)
            lag = sp.Symbol(f"L_reel{i + 1}")
            definitions.append((lag, lags[i]))
        phase = xi[i] - lag
        c, s = sp.cos(phase), sp.sin(phase)
        w = rate_syms[i] - _rate(lags[i], chi, dchi)
        dw = ddxi_syms[i] - _acceleration(lags[i], chi, dchi, acc_syms)
        r, dr, ddr = _scaled(in_phase, chi[i], dchi[i], acc_syms[i])
        a = r * c + b[i]
        da = dr * c - r * s * w
        dda = ddr * c - 2 * dr * s * w - r * c * w**2 - r * s * dw
        if gains[i][1] != 0:  # the quadrature part, -S sin(psi)
            q, dq, ddq = _scaled(quadrature, chi[i], dchi[i], acc_syms[i])
            a -= q * s
            da -= dq * s + q * c * w
            dda -= ddq * s + 2 * dq * c * w - q * s * w**2 + q * c * dw
        reel.append((a, da, dda))
    return CpgTerms(rhs, tuple(reel), tuple(definitions))


def _scaled(
    gain: tuple[sp.Expr, sp.Expr, sp.Expr], chi: sp.Symbol, dchi: sp.Symbol, ddchi: sp.Symbol
) -> tuple[sp.Expr, sp.Expr, sp.Expr]:
    """(G chi, its rate, its acceleration) given (G, D(G), D2(G))."""
    g, dg, ddg = gain
    return g * chi, g * dchi + dg * chi, g * ddchi + 2 * dg * dchi + ddg * chi


def _named(
    gain: sp.Expr, name: str, chi: Sequence[sp.Symbol], dchi: Sequence[sp.Expr], ddchi: Sequence[sp.Expr]
) -> tuple[tuple[sp.Expr, sp.Expr, sp.Expr], list[tuple[sp.Symbol, sp.Expr]]]:
    """(G, D(G), D2(G)) as named symbols (those that are not identically 0 or 1), and their definitions."""
    if gain == 1 or gain == 0:
        return (gain, sp.Integer(0), sp.Integer(0)), []
    values = (gain, _rate(gain, chi, dchi), _acceleration(gain, chi, dchi, ddchi))
    out, defs = [], []
    for prefix, value in zip(("", "d", "dd"), values):
        if value == 0:
            out.append(sp.Integer(0))
            continue
        sym = sp.Symbol(prefix + name)
        defs.append((sym, value))
        out.append(sym)
    return (out[0], out[1], out[2]), defs


def wire_angles(reel: tuple[tuple[sp.Expr, ...], ...], p: dict[str, sp.Symbol]) -> dict[str, tuple[sp.Expr, ...]]:
    """Arc central angles (and their two rates) from the reel angles: Eq. 3."""
    beta1 = tuple(p["k1"] * a for a in reel[0])
    beta2 = tuple(p["k2"] * a2 - b1 for a2, b1 in zip(reel[1], beta1))
    return {"beta1": beta1, "beta2": beta2}
