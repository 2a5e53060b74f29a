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

``derive`` runs the steps in this order, each a function below: the context and
the effects' terms (cheap, and where a broken effect is refused), the
definitions, the residual E (loads projected on the partial velocities, then the
springs), and the energies, momenta and marker the generated code reports.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import sympy as sp

from codegen.chain import Chain
from codegen.context import SPEED_EPS, Context, build_context
from codegen.cpg import CpgTerms, cpg, wire_angles
from codegen.effects import in_layout_order, library, parameter_layout
from codegen.effects.base import Effect, GeneralizedForce, LinkForce, LinkMoment, Load
from codegen.kinematics import ChainKinematics, chain_kinematics, perp, rot
from codegen.loads import Gathered, gather
from codegen.parameters import STATE, Param
from codegen.special import sinc0, sinc1, sinc2

__all__ = ["SPEED_EPS", "Context", "Model", "derive"]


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


def derive(chain: Chain, effects: Sequence[Effect] | None = None) -> Model:
    """Derive the equations of motion of ``chain`` with ``effects`` (default: the library).

    Raises ``EffectError`` (one line naming the file) for an effect that cannot go
    into the model, before any of the expensive steps.
    """
    effects = in_layout_order(library() if effects is None else effects)
    params = parameter_layout(effects)
    xs = {n: sp.Symbol(n) for n in STATE}
    p = {q.name: sp.Symbol(q.name) for q in params}
    kin = chain_kinematics(chain)
    if kin.springs and [s[0] for s in kin.springs] != ["Phi"]:
        raise ValueError("the state layout has one passive coordinate, Phi")
    ctx = build_context(chain, kin, p, xs)
    gathered = gather(effects, ctx, tuple(kin.coordinate_index))
    defs, cpg_terms = definitions(chain, kin, xs, p, gathered)
    resid = residual(kin, gathered.loads)
    potential = add_springs(kin, p, resid)
    resid = sp.Matrix(resid)
    mass = resid.jacobian(kin.unknowns)
    force = -resid.subs({z: 0 for z in kin.unknowns})
    kinetic, lin_mom, ang_mom = energy_and_momenta(kin)
    pos, vel = marker(xs, p)
    return Model(
        chain,
        effects,
        params,
        list(xs.values()),
        list(p.values()),
        defs,
        mass,
        force,
        cpg_terms.rhs,
        kinetic,
        potential,
        lin_mom,
        ang_mom,
        pos,
        vel,
        tuple(r[0] for r in cpg_terms.reel),
        kin.tail_tip,
    )


def _head_frame(load: LinkForce, kin: ChainKinematics) -> sp.Matrix:
    link = kin.links[load.link]
    f = sp.Matrix(load.force)
    return link.to_head(f) if load.frame == "link" else f


def residual(kin: ChainKinematics, loads: Sequence[Load]) -> list[sp.Expr]:
    """E_k without the springs: each link's (m a - F, I alpha - tau) on its partial velocities, minus Q_k.

    Loads are summed per link first so that each link's inertia and load are
    projected once (the expressions stay small).
    """
    n = len(kin.speeds)
    coord_index = kin.coordinate_index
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
    return resid


def add_springs(kin: ChainKinematics, p: dict[str, sp.Symbol], resid: list[sp.Expr]) -> sp.Expr:
    """Add dV/dq of each passive joint's spring to ``resid`` (in place); returns V.

    The spring pulls toward its rest angle (the fin toward half the second arc's
    angle), so V is written in the deflection and differentiated in the coordinate.
    """
    coord_index = kin.coordinate_index
    potential = sp.Integer(0)
    for coord, value, rest, stiffness in kin.springs:
        spring = p[stiffness] * (value - rest) ** 2 / 2
        potential += spring
        resid[coord_index[coord]] += sp.diff(spring, value)
    return potential


def definitions(
    chain: Chain, kin: ChainKinematics, xs: dict[str, sp.Symbol], p: dict[str, sp.Symbol], gathered: Gathered
) -> tuple[list[tuple[sp.Symbol, sp.Expr]], CpgTerms]:
    """How each intermediate symbol follows from x and p, in evaluation order; and the CPG's terms.

    Order: head-frame speeds, the water's head-frame velocity, the CPG rates and
    reel angles (with the effects' phase lags and gains), the arc angles, the chord lengths,
    then the kinematics' own named scalars, which use all of these.
    """
    theta = xs["Theta"]
    c, s = sp.cos(theta), sp.sin(theta)
    current = gathered.current
    defs: list[tuple[sp.Symbol, sp.Expr]] = [
        (kin.speeds[0], c * xs["dX"] + s * xs["dY"]),
        (kin.speeds[1], -s * xs["dX"] + c * xs["dY"]),
        (kin.water[0], c * current[0] + s * current[1]),
        (kin.water[1], -s * current[0] + c * current[1]),
    ]
    terms = cpg(xs, p, gathered.lags, gathered.gains)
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
    return defs, terms


def _cross(a: sp.Matrix, b: sp.Matrix) -> sp.Expr:
    return a[0] * b[1] - a[1] * b[0]


def energy_and_momenta(kin: ChainKinematics) -> tuple[sp.Expr, sp.Matrix, sp.Expr]:
    """Kinetic energy (physical masses), linear momentum (head frame) and angular momentum about the CM.

    Physical masses only: added mass is a load of the water on the fish, not part
    of the fish's own energy or momentum.
    """
    links = kin.links
    kinetic = sum((lk.mass * (lk.w.T * lk.w)[0] + lk.link.yaw_inertia * lk.omega**2) / 2 for lk in links)
    total = sum(lk.mass for lk in links)
    lin_mom = sum((lk.mass * lk.w for lk in links), sp.zeros(2, 1))
    first = sum((lk.mass * lk.rho for lk in links), sp.zeros(2, 1))
    ang_mom = (
        sum(lk.mass * _cross(lk.rho, lk.w) + lk.link.yaw_inertia * lk.omega for lk in links)
        - _cross(first, lin_mom) / total
    )
    return kinetic, lin_mom, ang_mom


def marker(xs: dict[str, sp.Symbol], p: dict[str, sp.Symbol]) -> tuple[sp.Matrix, sp.Matrix]:
    """World position and velocity of the tracked point (``marker_x, marker_y`` in the head frame)."""
    theta = xs["Theta"]
    offset = sp.Matrix([p["marker_x"], p["marker_y"]])
    head_rot = rot(sp.cos(theta), sp.sin(theta))
    pos = sp.Matrix([xs["X"], xs["Y"]]) + head_rot * offset
    vel = sp.Matrix([xs["dX"], xs["dY"]]) + xs["dTheta"] * head_rot * perp(offset)
    return pos, vel
