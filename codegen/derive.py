"""Lagrange's equations of the fish, written as M(x, p) z = F(x, p).

For a holonomic chain Lagrange's equations d/dt dL/d(dq) - dL/dq = Q are,
term by term, the projection of Newton-Euler onto the partial velocities
(Lagrange's identity d/dt dT/d(dq_k) - dT/dq_k = sum_i m_i a_i . dr_i/dq_k +
I_i alpha_i dtheta_i/dq_k). We evaluate them in that form, which needs no
symbolic differentiation of T and keeps the expressions small:

    E_k = sum_i  dw_i/du_k . (m_i a_i - F_i)  +  domega_i/du_k (I_i alpha_i - tau_i)
          - Q_k(generalized) + dV/dq_k = 0,

with u = (u_x, u_y, dTheta, dPhi) the head-frame generalized speeds
(u_x, u_y = R(Theta)^T (dX, dY)) and z = (A_x, A_y, ddTheta, ddPhi) their
accelerations (A = R^T (ddX, ddY)). E is linear in z: M = dE/dz (symmetric,
shape-only), F = -E(z = 0). ``emit.py`` turns z into ddq = (R A, ddTheta, ddPhi);
in the coordinates q the same equations read T M T^T ddq = T F, T = diag(R, 1, 1).
A test checks them against a numerical Lagrangian (finite differences of T, V).

Everything is written in symbols; ``Model.definitions`` says how each
intermediate symbol (head-frame speeds, current, reel angles, beta, chord
lengths) follows from the state x and the parameters p, in order.
"""

from __future__ import annotations

from dataclasses import dataclass

import sympy as sp

from codegen.chain import Chain
from codegen.cpg import cpg, wire_angles
from codegen.effects import library
from codegen.effects.base import Effect, GeneralizedForce, LinkForce, LinkMoment, Load
from codegen.hydro import paper_loads
from codegen.kinematics import ChainKinematics, LinkKinematics, chain_kinematics, perp, rot
from codegen.parameters import STATE, Param, layout
from codegen.special import sinc0, sinc1, sinc2

#: |v| is smoothed as sqrt(|v|^2 + EPS^2) [m/s] so its derivative exists at rest (the
#: fish starts at rest); it differs from |v| by < EPS^2 / (2|v|), 1e-12 m/s at 0.5 m/s.
SPEED_EPS = 1e-6


@dataclass
class Context:
    """What effects see while they build their terms (see effects/base.py)."""

    p: dict[str, sp.Symbol]
    links: list[LinkKinematics]
    rate: dict[str, sp.Expr]
    rest_rate: dict[str, sp.Expr]
    nu: tuple[sp.Symbol, ...]
    rho: float
    water_head: sp.Matrix  # the water's velocity, head frame

    @staticmethod
    def speed(vx: sp.Expr, vy: sp.Expr) -> sp.Expr:
        """|v|, smoothed at 0 (see SPEED_EPS)."""
        eps = sp.Float(SPEED_EPS)
        return sp.sqrt(vx**2 + vy**2 + eps**2)


@dataclass
class Model:
    """The derived model: symbols, definitions and the expressions to emit."""

    chain: Chain
    effects: tuple[Effect, ...]
    params: tuple[Param, ...]
    x: list[sp.Symbol]
    p: list[sp.Symbol]
    definitions: list[tuple[sp.Symbol, sp.Expr]]
    mass: sp.Matrix  # M_h, head-frame
    force: sp.Matrix  # F_h
    cpg_rhs: tuple[sp.Expr, ...]
    kinetic: sp.Expr
    potential: sp.Expr
    momentum_head: sp.Matrix  # linear momentum, head-frame components
    angular_momentum: sp.Expr  # about the system CM
    marker_pos: sp.Matrix  # world
    marker_vel: sp.Matrix  # world
    reel: tuple[sp.Expr, ...]  # A_1, A_2
    tail_tip_head: sp.Matrix  # head-frame tail tip


def _head_frame(load: Load, kin: ChainKinematics) -> sp.Matrix:
    link = kin.links[load.link]
    f = sp.Matrix(load.force)
    return link.to_head(f) if load.frame == "link" else f


def derive(chain: Chain, effects: tuple[Effect, ...] | None = None) -> Model:
    """Derive the equations of motion of ``chain`` with ``effects`` (default: the library)."""
    effects = library() if effects is None else effects
    params = layout(tuple(q for eff in effects for q in eff.parameters))
    x = [sp.Symbol(n) for n in STATE]
    xs = dict(zip(STATE, x))
    p = {q.name: sp.Symbol(q.name) for q in params}
    kin = chain_kinematics(chain)
    if kin.springs and [s[0] for s in kin.springs] != ["Phi"]:
        raise ValueError("the state layout has one passive coordinate, Phi")

    ucx, ucy = sp.symbols("uc_hx uc_hy")  # head-frame water velocity
    for link in kin.links:
        link.v_rel = kin.scalars.name(f"vrel{link.index}", link.to_link(link.w - sp.Matrix([ucx, ucy])))
    ts = kin.scalars
    rate = {"Theta": xs["dTheta"], "Phi": xs["dPhi"]}
    rate.update({name: sym[1] for name, sym in kin.inputs.items()})
    rest_rate = {coord: ts.dt(rest) for coord, _, rest, _ in kin.springs}
    ctx = Context(p, kin.links, rate, rest_rate, (p["nu1"], p["nu2"]), chain.rho, sp.Matrix([ucx, ucy]))

    loads = list(paper_loads(ctx))
    current = [sp.Integer(0), sp.Integer(0)]
    lags = [sp.Integer(0), sp.Integer(0)]
    for eff in effects:
        terms = eff.terms(ctx)
        loads.extend(terms.loads)
        if terms.current is not None:
            current = [c + d for c, d in zip(current, terms.current)]
        if terms.reel_phase_lag is not None:
            lags = [c + d for c, d in zip(lags, terms.reel_phase_lag)]

    speeds, unknowns = kin.speeds, kin.unknowns
    n = len(speeds)
    coord_index = {"Theta": 2} | {c[0]: 3 + k for k, c in enumerate(kin.springs)}
    resid = [sp.Integer(0)] * n
    forces = {i: sp.zeros(2, 1) for i in range(len(kin.links))}
    moments = {i: sp.Integer(0) for i in range(len(kin.links))}
    for load in loads:
        if isinstance(load, LinkForce):
            forces[load.link] += _head_frame(load, kin)
        elif isinstance(load, LinkMoment):
            moments[load.link] += load.moment
        elif isinstance(load, GeneralizedForce):
            resid[coord_index[load.coordinate]] -= load.value
        else:
            raise TypeError(f"unknown load {load!r}")
    for i, link in enumerate(kin.links):
        lin = link.mass * link.a - forces[i]
        rot_ = link.link.yaw_inertia * link.alpha - moments[i]
        for k in range(n):
            resid[k] += (link.partials[k].T * lin)[0] + link.omega_partials[k] * rot_
    potential = sp.Integer(0)
    for coord, value, rest, stiffness in kin.springs:
        spring = p[stiffness] * (value - rest) ** 2 / 2
        potential += spring
        resid[coord_index[coord]] += sp.diff(spring, value)

    resid = sp.Matrix(resid)
    mass = resid.jacobian(unknowns)
    force = -resid.subs({z: 0 for z in unknowns})

    # Definitions of the intermediate symbols, in evaluation order.
    theta = xs["Theta"]
    c, s = sp.cos(theta), sp.sin(theta)
    defs: list[tuple[sp.Symbol, sp.Expr]] = [
        (speeds[0], c * xs["dX"] + s * xs["dY"]),
        (speeds[1], -s * xs["dX"] + c * xs["dY"]),
        (ucx, c * current[0] + s * current[1]),
        (ucy, -s * current[0] + c * current[1]),
    ]
    terms = cpg(xs, p, tuple(lags))
    defs.extend(terms.definitions)
    for name, derivs in wire_angles(terms.reel, p).items():
        defs.extend(zip(kin.inputs[name], derivs))
    for i, (l_, dl, ddl) in kin.lengths.items():
        beta, dbeta, ddbeta = kin.inputs[chain.links[i].joint.beta]
        half = beta / 2
        lh = sp.Float(chain.links[i].length)
        defs += [
            (l_, lh * sinc0(half)),
            (dl, lh * sinc1(half) * dbeta / 2),
            (ddl, lh * (sinc2(half) * dbeta**2 / 4 + sinc1(half) * ddbeta / 2)),
        ]
    defs.extend(kin.scalars.definitions)

    kinetic = sum((lk.mass * (lk.w.T * lk.w)[0] + lk.link.yaw_inertia * lk.omega**2) / 2 for lk in kin.links)
    total = sum(lk.mass for lk in kin.links)
    lin_mom = sum((lk.mass * lk.w for lk in kin.links), sp.zeros(2, 1))
    first = sum((lk.mass * lk.rho for lk in kin.links), sp.zeros(2, 1))

    def cross(a: sp.Matrix, b: sp.Matrix) -> sp.Expr:
        return a[0] * b[1] - a[1] * b[0]

    ang_mom = (
        sum(lk.mass * cross(lk.rho, lk.w) + lk.link.yaw_inertia * lk.omega for lk in kin.links)
        - cross(first, lin_mom) / total
    )
    marker = sp.Matrix([p["marker_x"], p["marker_y"]])
    head_rot = rot(c, s)
    pos = sp.Matrix([xs["X"], xs["Y"]]) + head_rot * marker
    vel = sp.Matrix([xs["dX"], xs["dY"]]) + xs["dTheta"] * head_rot * perp(marker)
    return Model(
        chain,
        effects,
        params,
        x,
        list(p.values()),
        defs,
        mass,
        force,
        terms.rhs,
        kinetic,
        potential,
        lin_mom,
        ang_mom,
        pos,
        vel,
        tuple(r[0] for r in terms.reel),
        kin.tail_tip,
    )
