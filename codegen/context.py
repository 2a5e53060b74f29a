"""What an effect sees while it builds its terms: ``Context`` (see effects/base.py).

It lives in its own module, apart from ``derive``, so that the effects, the
paper's loads (``hydro``) and ``derive`` can all name it without importing each
other: ``context`` depends only on the kinematics.
"""

from __future__ import annotations

from dataclasses import dataclass

import sympy as sp

from codegen.chain import Chain
from codegen.kinematics import ChainKinematics, LinkKinematics

#: |v| is smoothed as sqrt(|v|^2 + EPS^2) [m/s] so its derivative exists at rest (the
#: fish starts at rest); it differs from |v| by < EPS^2 / (2|v|), 1e-12 m/s at 0.5 m/s.
SPEED_EPS = 1e-6


@dataclass
class Context:
    """The symbols an effect may use (listed in effects/base.py)."""

    p: dict[str, sp.Symbol]
    links: list[LinkKinematics]
    rate: dict[str, sp.Expr]
    rest_rate: dict[str, sp.Expr]
    nu: tuple[sp.Symbol, ...]
    rho: float
    water_head: sp.Matrix  # the water's velocity, head frame
    amplitude: tuple[sp.Symbol, ...] = ()  # the CPG amplitudes chi_i (state symbols)

    @staticmethod
    def speed(vx: sp.Expr, vy: sp.Expr) -> sp.Expr:
        """|v|, smoothed at 0 (see SPEED_EPS)."""
        eps = sp.Float(SPEED_EPS)
        return sp.sqrt(vx**2 + vy**2 + eps**2)

    def symbols(self) -> set[sp.Symbol]:
        """Every symbol reachable through this context: the only ones an effect's terms may contain.

        A symbol outside this set (an effect's own ``sp.Symbol("x")``) would have no
        definition in the generated code, so effects are checked against it up front.
        """
        exprs: list[sp.Expr | sp.Matrix] = [*self.p.values(), *self.rate.values(), *self.rest_rate.values()]
        exprs += [*self.nu, *self.amplitude, self.water_head]
        for lk in self.links:
            exprs += [lk.cos_psi, lk.sin_psi, lk.dpsi, lk.ddpsi, lk.start, lk.rho, lk.w, lk.a, lk.v_rel]
            exprs += [lk.omega, lk.alpha, lk.length, *lk.partials, *lk.omega_partials]
        found: set[sp.Symbol] = set()
        for e in exprs:
            found |= sp.sympify(e).free_symbols
        return found


def build_context(chain: Chain, kin: ChainKinematics, p: dict[str, sp.Symbol], state: dict[str, sp.Symbol]) -> Context:
    """The context of ``chain``'s kinematics ``kin`` with parameter symbols ``p`` and state symbols ``state``."""
    rate = {"Theta": state["dTheta"], "Phi": state["dPhi"]}
    rate.update({name: sym[1] for name, sym in kin.inputs.items()})
    rest_rate = {coord: kin.scalars.dt(rest) for coord, _, rest, _ in kin.springs}
    nu, amplitude = (p["nu1"], p["nu2"]), (state["chi1"], state["chi2"])
    return Context(p, kin.links, rate, rest_rate, nu, chain.rho, kin.water, amplitude)
