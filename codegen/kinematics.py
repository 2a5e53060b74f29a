"""Planar kinematics of a chain in the head frame C_0 (SymPy).

Everything is expressed in the head frame, so the mass matrix depends only on
the shape (beta, Phi), never on the heading: with R = R(Theta), u = R^T dP_0/dt
the head-frame velocity of O_0, rho_i the head-frame position of CM_i relative
to O_0 and S the 90-degree rotation,

    w_i = u + dTheta S rho_i + drho_i/dt                       (velocity of CM_i)
    a_i = A + ddTheta S rho_i + 2 dTheta S drho_i/dt
            - dTheta^2 rho_i + d2rho_i/dt2                      (acceleration of CM_i)

with A = R^T d2P_0/dt2. Time derivatives of rho_i run through the shape
scalars (prescribed inputs, chord lengths, passive angles) by the chain rule.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import sympy as sp

from codegen.chain import ArcJoint, Chain, Link, PassiveJoint, PrescribedJoint


def rot(angle: sp.Expr) -> sp.Matrix:
    """R(angle), the planar rotation matrix."""
    c, s = sp.cos(angle), sp.sin(angle)
    return sp.Matrix([[c, -s], [s, c]])


def perp(v: sp.Matrix) -> sp.Matrix:
    """S v: v turned by +90 degrees."""
    return sp.Matrix([-v[1], v[0]])


def e(angle: sp.Expr) -> sp.Matrix:
    return sp.Matrix([sp.cos(angle), sp.sin(angle)])


@dataclass
class TimeScalars:
    """Scalars that vary in time, each with a value, rate and acceleration symbol.

    ``dt`` differentiates an expression along time by the chain rule; symbols
    not registered here are constant.
    """

    value: dict[str, sp.Symbol] = field(default_factory=dict)
    rate_of: dict[sp.Symbol, sp.Symbol] = field(default_factory=dict)

    def add(self, name: str, accel: sp.Symbol | None = None) -> tuple[sp.Symbol, sp.Symbol, sp.Symbol]:
        s, ds = sp.Symbol(name), sp.Symbol(f"d{name}")
        dds = accel if accel is not None else sp.Symbol(f"dd{name}")
        self.value[name] = s
        self.rate_of[s] = ds
        self.rate_of[ds] = dds
        return s, ds, dds

    def rate(self, name: str) -> sp.Symbol:
        return self.rate_of[self.value[name]]

    def dt(self, expr: sp.Expr | sp.Matrix) -> sp.Expr | sp.Matrix:
        if isinstance(expr, sp.MatrixBase):
            return expr.applyfunc(self.dt)
        present = sorted(expr.free_symbols & set(self.rate_of), key=lambda s: s.name)
        return sp.Add(*[sp.diff(expr, s) * self.rate_of[s] for s in present])


@dataclass
class LinkKinematics:
    """Head-frame kinematics of one link's CM (see module docstring)."""

    index: int
    link: Link
    psi: sp.Expr  # angle relative to the head
    dpsi: sp.Expr
    ddpsi: sp.Expr
    start: sp.Matrix  # head-frame position of the start joint
    rho: sp.Matrix  # head-frame position of CM_i
    w: sp.Matrix  # head-frame velocity of CM_i
    a: sp.Matrix  # head-frame acceleration of CM_i (linear in the unknowns)
    omega: sp.Expr  # dtheta_i/dt
    alpha: sp.Expr  # d2theta_i/dt2
    length: sp.Expr
    v_rel: sp.Matrix = None  # link-frame velocity relative to the water, set by derive

    @property
    def mass(self) -> float:
        return self.link.mass

    @property
    def area_x(self) -> float:
        return self.link.area_x

    @property
    def area_y(self) -> float:
        return self.link.area_y

    def to_link(self, v: sp.Matrix) -> sp.Matrix:
        """Head-frame vector -> components in the link frame C_i."""
        return rot(self.psi).T * v

    def to_head(self, v: sp.Matrix) -> sp.Matrix:
        return rot(self.psi) * v


@dataclass
class ChainKinematics:
    """All links' kinematics plus the symbols they are written in."""

    links: list[LinkKinematics]
    scalars: TimeScalars
    speeds: list[sp.Symbol]  # generalized speeds: ux, uy, dTheta, d<passive>...
    unknowns: list[sp.Symbol]  # their accelerations: Ax, Ay, ddTheta, dd<passive>...
    inputs: dict[str, tuple[sp.Symbol, sp.Symbol, sp.Symbol]]  # prescribed name -> (v, rate, accel)
    lengths: dict[int, tuple[sp.Symbol, sp.Symbol, sp.Symbol]]  # arc link -> chord (l, dl, ddl)
    springs: list[tuple[str, sp.Symbol, sp.Expr, str]]  # (coordinate, value, rest angle, stiffness)
    tail_tip: sp.Matrix


def chain_kinematics(chain: Chain) -> ChainKinematics:
    """Head-frame kinematics of every link of ``chain``."""
    ts = TimeScalars()
    ux, uy, dtheta = sp.symbols("ux uy dTheta")
    ax, ay, ddtheta = sp.symbols("Ax Ay ddTheta")
    speeds, unknowns = [ux, uy, dtheta], [ax, ay, ddtheta]
    inputs, lengths, springs = {}, {}, []

    links, start, psi, prev_beta = [], sp.zeros(2, 1), sp.Integer(0), sp.Integer(0)
    for i, link in enumerate(chain.links):
        joint = link.joint
        if isinstance(joint, ArcJoint):
            beta = ts.add(joint.beta)
            inputs[joint.beta] = beta
            psi = psi + prev_beta / 2 + beta[0] / 2
            length = ts.add(f"l{i}")
            lengths[i] = length
            length = length[0]
            prev_beta = beta[0]
        else:
            if isinstance(joint, PassiveJoint):
                acc = sp.Symbol(f"dd{joint.coordinate}")
                angle = ts.add(joint.coordinate, accel=acc)
                speeds.append(angle[1])
                unknowns.append(acc)
                springs.append((joint.coordinate, angle[0], prev_beta / 2, joint.stiffness))
                psi = psi + angle[0]
            elif isinstance(joint, PrescribedJoint):
                angle = ts.add(joint.angle)
                inputs[joint.angle] = angle
                psi = psi + angle[0]
            length = sp.Float(link.length)
            prev_beta = sp.Integer(0)
        cm = length / 2 if link.cm is None else sp.Float(link.cm)
        rho = start + cm * e(psi)
        drho = ts.dt(rho)
        ddrho = ts.dt(drho)
        dpsi = ts.dt(psi)
        ddpsi = ts.dt(dpsi)
        w = sp.Matrix([ux, uy]) + dtheta * perp(rho) + drho
        a = (sp.Matrix([ax, ay]) + ddtheta * perp(rho) + 2 * dtheta * perp(drho)
             - dtheta**2 * rho + ddrho)
        links.append(LinkKinematics(i, link, psi, dpsi, ddpsi, start, rho, w, a,
                                    dtheta + dpsi, ddtheta + ddpsi, length))
        start = start + length * e(psi)
    return ChainKinematics(links, ts, speeds, unknowns, inputs, lengths, springs, start)
