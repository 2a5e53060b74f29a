"""The paper's hydrodynamic loads (Eq. 18-20), in the effects' load language.

Added mass (Eq. 18): F_a,i = -c_m m_i d2r_i/dt2 at CM_i, both in-plane
components; it is proportional to the unknown accelerations and so lands in
the mass matrix. Drag (Eq. 19-20): in the link frame C_i, with v the
velocity of CM_i relative to the water,

    F_d,i = [-1/2 c_f,i rho S_x,i |v_x| v_x,  -1/2 c_d,i rho S_y,i |v_y| v_y].
"""

from __future__ import annotations

import sympy as sp

from codegen.context import Context
from codegen.effects.base import LinkForce, Load


def paper_loads(ctx: Context) -> tuple[Load, ...]:
    """Added-mass and drag loads on every link."""
    loads: list[Load] = []
    for i, link in enumerate(ctx.links):
        added = -ctx.p[link.link.added_mass] * link.mass * link.a
        loads.append(LinkForce(i, (added[0], added[1]), "head"))
        vx, vy = link.v_rel
        c_f, c_d = ctx.p[link.link.friction], ctx.p[link.link.drag]
        drag_x = -sp.Rational(1, 2) * c_f * ctx.rho * link.area_x * sp.Abs(vx) * vx
        drag_y = -sp.Rational(1, 2) * c_d * ctx.rho * link.area_y * sp.Abs(vy) * vy
        loads.append(LinkForce(i, (drag_x, drag_y), "link"))
    return tuple(loads)
