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
Drag needs each CM's velocity relative to the water in its own link frame,
v_rel,i = R(psi_i)^T (w_i - u_w), with u_w the water's head-frame velocity: a
pair of symbols (``ChainKinematics.water``) that ``derive`` defines from the
effects' currents, so the kinematics need not know which effects exist.

Orientations are unit phasors (cos, sin) of the joint half-angles and passive
angles, composed by complex multiplication: link angles are sums of those, so
every position, velocity and acceleration is a polynomial in a few cosines and
sines, and the generated code takes one sine/cosine pair per joint angle.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import sympy as sp

from codegen.chain import ArcJoint, Chain, Link, PassiveJoint, PrescribedJoint


def rot(c: sp.Expr, s: sp.Expr) -> sp.Matrix:
    """R(angle) from its cosine and sine."""
    return sp.Matrix([[c, -s], [s, c]])


def perp(v: sp.Matrix) -> sp.Matrix:
    """S v: v turned by +90 degrees."""
    return sp.Matrix([-v[1], v[0]])


@dataclass
class TimeScalars:
    """Scalars that vary in time, each with its rate (an expression) and acceleration.

    ``dt`` differentiates an expression along time by the chain rule; symbols
    not registered here are constant.
    """

    rate_of: dict[sp.Symbol, sp.Expr] = field(default_factory=dict)
    definitions: list[tuple[sp.Symbol, sp.Expr]] = field(default_factory=list)

    def add(self, name: str, accel: sp.Symbol | None = None) -> tuple[sp.Symbol, sp.Symbol, sp.Symbol]:
        s, ds = sp.Symbol(name), sp.Symbol(f"d{name}")
        dds = accel if accel is not None else sp.Symbol(f"dd{name}")
        self.rate_of[s] = ds
        self.rate_of[ds] = dds
        return s, ds, dds

    def phasor(self, name: str, angle: sp.Symbol, rate: sp.Expr) -> tuple[sp.Symbol, sp.Symbol]:
        """Symbols for (cos, sin) of ``angle``, defined later from it, with their rates."""
        c, s = sp.Symbol(f"c_{name}"), sp.Symbol(f"s_{name}")
        self.rate_of[c] = -s * rate
        self.rate_of[s] = c * rate
        self.definitions += [(c, sp.cos(angle)), (s, sp.sin(angle))]
        return c, s

    def composed(self, name: str, value: tuple[sp.Expr, sp.Expr], rate: sp.Expr) -> tuple[sp.Symbol, sp.Symbol]:
        """Symbols for a phasor computed from others (``value``) whose angle moves at ``rate``."""
        c, s = sp.Symbol(f"c_{name}"), sp.Symbol(f"s_{name}")
        self.rate_of[c] = -s * rate
        self.rate_of[s] = c * rate
        self.definitions += [(c, value[0]), (s, value[1])]
        return c, s

    def name(self, label: str, expr: sp.Expr | sp.Matrix) -> sp.Expr | sp.Matrix:
        """A symbol standing for ``expr`` (defined later from it), so expressions stay compact.

        Only for quantities that are not differentiated afterwards (their rates are unknown here).
        """
        if isinstance(expr, sp.MatrixBase):
            return sp.Matrix([self.name(f"{label}_{'xy'[k] if expr.rows == 2 else k}", e) for k, e in enumerate(expr)])
        if expr.is_Atom:
            return expr
        sym = sp.Symbol(label)
        self.definitions.append((sym, expr))
        return sym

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
    cos_psi: sp.Expr  # orientation relative to the head
    sin_psi: sp.Expr
    dpsi: sp.Expr
    ddpsi: sp.Expr
    start: sp.Matrix  # head-frame position of the start joint
    rho: sp.Matrix  # head-frame position of CM_i
    w: sp.Matrix  # head-frame velocity of CM_i
    a: sp.Matrix  # head-frame acceleration of CM_i (linear in the unknowns)
    omega: sp.Expr  # dtheta_i/dt
    alpha: sp.Expr  # d2theta_i/dt2
    length: sp.Expr
    partials: list[sp.Matrix]  # dw_i/du_k, head frame
    omega_partials: list[sp.Expr]  # domega_i/du_k
    v_rel: sp.Matrix = field(init=False, default=None)  # link frame, relative to the water (see chain_kinematics)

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
        return rot(self.cos_psi, self.sin_psi).T * v

    def to_head(self, v: sp.Matrix) -> sp.Matrix:
        return rot(self.cos_psi, self.sin_psi) * v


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
    water: sp.Matrix  # symbols of the water's head-frame velocity, defined by derive

    @property
    def coordinate_index(self) -> dict[str, int]:
        """Row of each coordinate a generalized force may act on (speeds: ux, uy, dTheta, passive...)."""
        return {"Theta": 2} | {spring[0]: 3 + k for k, spring in enumerate(self.springs)}


def _turn(c: sp.Expr, s: sp.Expr, dc: sp.Expr, ds: sp.Expr) -> tuple[sp.Expr, sp.Expr]:
    return c * dc - s * ds, s * dc + c * ds


def chain_kinematics(chain: Chain) -> ChainKinematics:
    """Head-frame kinematics of every link of ``chain``."""
    ts = TimeScalars()
    ux, uy, dtheta = sp.symbols("ux uy dTheta")
    ax, ay, ddtheta = sp.symbols("Ax Ay ddTheta")
    speeds, unknowns = [ux, uy, dtheta], [ax, ay, ddtheta]
    inputs, lengths, springs = {}, {}, []

    links, start = [], sp.zeros(2, 1)
    psi = sp.Integer(0)  # relative angle, for its rates only
    c, s = sp.Integer(1), sp.Integer(0)  # its phasor
    prev_half = None  # phasor of the previous arc's half angle
    prev_beta = sp.Integer(0)
    for i, link in enumerate(chain.links):
        joint = link.joint
        if isinstance(joint, ArcJoint):
            beta = ts.add(joint.beta)
            inputs[joint.beta] = beta
            half = ts.phasor(f"{joint.beta}_half", beta[0] / 2, beta[1] / 2)
            if prev_half is not None:
                c, s = _turn(c, s, *prev_half)
            c, s = _turn(c, s, *half)
            psi = psi + prev_beta / 2 + beta[0] / 2
            length = ts.add(f"l{i}")
            lengths[i] = length
            length = length[0]
            prev_half, prev_beta = half, beta[0]
        else:
            if isinstance(joint, PassiveJoint):
                acc = sp.Symbol(f"dd{joint.coordinate}")
                angle = ts.add(joint.coordinate, accel=acc)
                speeds.append(angle[1])
                unknowns.append(acc)
                springs.append((joint.coordinate, angle[0], prev_beta / 2, joint.stiffness))
            elif isinstance(joint, PrescribedJoint):
                angle = ts.add(joint.angle)
                inputs[joint.angle] = angle
            if joint is not None:
                psi = psi + angle[0]
                c, s = _turn(c, s, *ts.phasor(angle[0].name, angle[0], angle[1]))
            length = sp.Float(link.length)
            prev_half, prev_beta = None, sp.Integer(0)
        if joint is not None:
            # Name the link's phasor: its rates are -s dpsi, c dpsi whatever it is made of.
            c, s = ts.composed(f"psi{i}", (c, s), ts.dt(psi))
        cm = length / 2 if link.cm is None else sp.Float(link.cm)
        rho = start + cm * sp.Matrix([c, s])
        drho = ts.dt(rho)
        ddrho = ts.dt(drho)
        dpsi = ts.dt(psi)
        ddpsi = ts.dt(dpsi)
        # d rho / d q_k for each passive coordinate: the partial velocity of its speed.
        jac = [ts.name(f"J{i}_{u.name}", drho.diff(u)) for u in speeds[3:]]
        rho_n = ts.name(f"rho{i}", rho)
        drho_n = ts.name(f"drho{i}", drho.subs({u: 0 for u in speeds[3:]}))
        ddrho_n = ts.name(f"ddrho{i}", ddrho.subs({z: 0 for z in unknowns[3:]}))
        rel_vel = drho_n + sum((j * u for j, u in zip(jac, speeds[3:])), sp.zeros(2, 1))
        w = ts.name(f"w{i}", sp.Matrix([ux, uy]) + dtheta * perp(rho_n) + rel_vel)
        a0 = ts.name(f"a0_{i}", 2 * dtheta * perp(rel_vel) - dtheta**2 * rho_n + ddrho_n)
        a = (
            sp.Matrix([ax, ay])
            + ddtheta * perp(rho_n)
            + sum((j * z for j, z in zip(jac, unknowns[3:])), sp.zeros(2, 1))
            + a0
        )
        partials = [sp.Matrix([1, 0]), sp.Matrix([0, 1]), perp(rho_n), *jac]
        omega_partials = [sp.Integer(0), sp.Integer(0), sp.Integer(1), *(dpsi.diff(u) for u in speeds[3:])]
        links.append(
            LinkKinematics(
                i,
                link,
                c,
                s,
                dpsi,
                ddpsi,
                start,
                rho_n,
                w,
                a,
                dtheta + dpsi,
                ddtheta + ddpsi,
                length,
                partials,
                omega_partials,
            )
        )
        start = start + length * sp.Matrix([c, s])
    for lk in links:  # a passive joint further down the chain does not move earlier links
        lk.partials += [sp.zeros(2, 1)] * (len(speeds) - len(lk.partials))
        lk.omega_partials += [sp.Integer(0)] * (len(speeds) - len(lk.omega_partials))
    water = sp.Matrix(sp.symbols("uc_hx uc_hy"))
    for lk in links:  # named last, after every other kinematic symbol (their definitions come first)
        lk.v_rel = ts.name(f"vrel{lk.index}", lk.to_link(lk.w - water))
    return ChainKinematics(links, ts, speeds, unknowns, inputs, lengths, springs, start, water)
