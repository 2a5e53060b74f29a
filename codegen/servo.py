"""Servo load and power (MODEL.md Sec. 6): beta_1, beta_2 as extra coordinates of the same Lagrangian.

The equations of motion prescribe beta through the wires, so they never ask what
the wires pull with. Here beta is a coordinate like q, and its Lagrange equation,
evaluated along the motion, is the force the wires must supply:

    Q_beta_j = d/dt dL/d(dbeta_j) - dL/dbeta_j - Q^loads_beta_j
             = sum_i dw_i/d(dbeta_j) . (m_i a_i - F_i) + domega_i/d(dbeta_j) (I_i alpha_i - tau_i)
               - Q^gen_beta_j + dV/dbeta_j + (EI_j / lh_j) beta_j,

the same d'Alembert form as ``derive`` (Lagrange's identity), with every load
(added mass, drag, every effect's forces and moments) projected on beta by
virtual work. V is the fin spring 1/2 K_s (Phi - beta_2/2)^2, which depends on
beta_2; the last term is the spine's E_j = 1/2 (EI_j / lh_j) beta_j^2 (Eq. 15).
The partial velocities dw_i/d(dbeta_j) run through the chord lengths too:
dl_j/d(dbeta_j) = lh_j sinc'(beta_j/2) / 2.

Q_beta is linear in the unknown accelerations z = (A_x, A_y, ddTheta, ddPhi);
``emit`` evaluates it at the z the model's own M z = F gives, so the function
needs only (x, p). The reels turn by A_i with beta_1 = k1 A_1 and
beta_2 = k2 A_2 - beta_1, so by virtual work (Q_beta . dbeta = tau . dA)

    tau_D1 = k1 (Q_beta1 - Q_beta2),   tau_D2 = k2 Q_beta2,   P_i = tau_Di dA_i/dt.

How a generalized force of an effect reaches beta (the effect API names only the
coordinate it acts on): a generalized force on Theta is a moment on the head, so
it does no work on beta; one on a passive joint (Phi) is a moment across the
joint, on the fin and, reacted, on the spring's rest frame (the end tangent of
the arc before it, angle theta_2 + beta_2/2). Its projection on beta is then
-Q_Phi d(rest)/d(beta_j), exactly as the spring's own -dV/dbeta_j, so a damper
parallel to the spring (``pf_damping``) dissipates c_s (deflection rate)^2 and
never does work on a rigidly co-rotating fin.

The water power is what all loads take from the fish except the isotropic added
mass, -c_m m_i a_i . w_i = -d/dt (1/2 c_m m_i |w_i|^2), which is a kinetic energy
of the water and stores nothing over a cycle: drag, every effect (the lateral
added mass is not an energy's derivative, and pf_damping's dissipation counts
here too), each as force . velocity of its CM, moment . link rate, or generalized
force . its coordinate's rate (a passive joint's: the deflection rate).
"""

from __future__ import annotations

from dataclasses import dataclass

import sympy as sp

from codegen.chain import ArcJoint
from codegen.context import build_context
from codegen.cpg import cpg
from codegen.derive import Model
from codegen.effects.base import GeneralizedForce, LinkForce, LinkMoment, Load
from codegen.kinematics import ChainKinematics, LinkKinematics, chain_kinematics
from codegen.loads import gather
from codegen.special import sinc1

#: The spine stiffness parameters, one per elastic arc in chain order (``parameters.SPINE``).
SPINE_PARAMS = ("EI_1", "EI_2")


@dataclass(frozen=True)
class ServoTerms:
    """The servo quantities in the model's symbols; ``q_beta`` and ``water_power`` are linear in ``unknowns``."""

    q_beta: tuple[sp.Expr, ...]  # the wires' generalized forces on beta_1, beta_2 [N m]
    reel: tuple[sp.Expr, ...]  # A_1, A_2 [rad]
    reel_rate: tuple[sp.Expr, ...]  # dA_1/dt, dA_2/dt [rad/s]
    water_power: sp.Expr  # power the water (and every effect) takes from the fish [W]
    unknowns: tuple[sp.Symbol, ...]  # z = (A_x, A_y, ddTheta, ddPhi), head frame


def servo_terms(model: Model) -> ServoTerms:
    """Q_beta, the reel angles and rates and the water power of ``model``, in its own symbols.

    The kinematics and loads are rebuilt from the chain and effects: they name their
    symbols by name, so they are the very symbols ``model.definitions`` binds.
    """
    chain = model.chain
    xs = {s.name: s for s in model.x}
    p = {s.name: s for s in model.p}
    kin = chain_kinematics(chain)
    ctx = build_context(chain, kin, p, xs)
    gathered = gather(model.effects, ctx, tuple(kin.coordinate_index))
    arcs = [i for i, lk in enumerate(chain.links) if isinstance(lk.joint, ArcJoint)]
    if len(arcs) != len(SPINE_PARAMS):
        raise ValueError(f"the servo model drives {len(SPINE_PARAMS)} elastic arcs; the chain has {len(arcs)}")
    betas = [kin.inputs[chain.links[i].joint.beta] for i in arcs]
    q_beta = []
    for j, arc in enumerate(arcs):
        beta = betas[j][0]
        lin, ang = _beta_partials(kin, arcs, betas, j)
        q = _projected(kin, gathered.loads, lin, ang, beta)
        q += sum((sp.diff(k_s * (v - rest) ** 2 / 2, beta) for _, v, rest, k_s in _springs(kin, p)), sp.Integer(0))
        q += p[SPINE_PARAMS[j]] / sp.Float(chain.links[arc].length) * beta
        q_beta.append(q)
    reel = cpg(xs, p, gathered.lags, gathered.gains).reel
    return ServoTerms(
        tuple(q_beta),
        tuple(r[0] for r in reel),
        tuple(r[1] for r in reel),
        water_power(kin, gathered.loads, ctx.rate, ctx.rest_rate, p["c_m"]),
        tuple(kin.unknowns),
    )


def _springs(kin: ChainKinematics, p: dict[str, sp.Symbol]) -> list[tuple[str, sp.Symbol, sp.Expr, sp.Symbol]]:
    return [(coord, value, rest, p[stiffness]) for coord, value, rest, stiffness in kin.springs]


def _beta_partials(
    kin: ChainKinematics, arcs: list[int], betas: list[tuple[sp.Symbol, ...]], j: int
) -> tuple[list[sp.Matrix], list[sp.Expr]]:
    """dw_i/d(dbeta_j) (head frame) and domega_i/d(dbeta_j) of every link.

    The CM velocity is rebuilt from the unnamed position (start joint plus the CM
    offset along the link) so that it can be differentiated in dbeta_j, through the
    joint phasors and through the chord length l_j (dl_j = lh_j sinc'(beta_j/2) dbeta_j/2).
    """
    dbeta = betas[j][1]
    arc = arcs[j]
    dl = kin.lengths[arc][1]
    dl_ddbeta = sp.Float(kin.links[arc].link.length) * sinc1(betas[j][0] / 2) / 2
    lin, ang = [], []
    for lk in kin.links:
        cm = lk.length / 2 if lk.link.cm is None else sp.Float(lk.link.cm)
        drho = kin.scalars.dt(lk.start + cm * sp.Matrix([lk.cos_psi, lk.sin_psi]))
        lin.append(drho.diff(dbeta) + drho.diff(dl) * dl_ddbeta)
        ang.append(sp.diff(lk.dpsi, dbeta))
    return lin, ang


def _head_force(lk: LinkKinematics, load: LinkForce) -> sp.Matrix:
    f = sp.Matrix(load.force)
    return lk.to_head(f) if load.frame == "link" else f


def _projected(
    kin: ChainKinematics, loads: tuple[Load, ...], lin: list[sp.Matrix], ang: list[sp.Expr], beta: sp.Symbol
) -> sp.Expr:
    """sum_i lin_i . (m_i a_i - F_i) + ang_i (I_i alpha_i - tau_i) - Q^gen: inertia minus loads on beta."""
    forces = {lk.index: sp.zeros(2, 1) for lk in kin.links}
    moments = {lk.index: sp.Integer(0) for lk in kin.links}
    out = sp.Integer(0)
    rests = {coord: rest for coord, _, rest, _ in kin.springs}
    for load in loads:
        if isinstance(load, LinkForce):
            forces[load.link] += _head_force(kin.links[load.link], load)
        elif isinstance(load, LinkMoment):
            moments[load.link] += load.moment
        elif isinstance(load, GeneralizedForce):
            if load.coordinate in rests:  # a moment across the joint, reacted on the spring's rest frame
                out += load.value * sp.diff(rests[load.coordinate], beta)
            elif load.coordinate != "Theta":  # Theta: a moment on the head, no work on beta
                raise ValueError(f"no beta projection for a generalized force on {load.coordinate!r}")
        else:
            raise TypeError(f"unknown load {load!r}")
    for lk in kin.links:
        out += (lin[lk.index].T * (lk.mass * lk.a - forces[lk.index]))[0]
        out += ang[lk.index] * (lk.link.yaw_inertia * lk.alpha - moments[lk.index])
    return out


def water_power(
    kin: ChainKinematics,
    loads: tuple[Load, ...],
    rate: dict[str, sp.Expr],
    rest_rate: dict[str, sp.Expr],
    c_m: sp.Symbol,
) -> sp.Expr:
    """Power taken from the fish by every load but the isotropic added mass (a kinetic energy)."""
    power = sp.Integer(0)
    for load in loads:
        if isinstance(load, LinkForce):
            lk = kin.links[load.link]
            power += (_head_force(lk, load).T * lk.w)[0]
        elif isinstance(load, LinkMoment):
            power += load.moment * kin.links[load.link].omega
        elif isinstance(load, GeneralizedForce):
            power += load.value * (rate[load.coordinate] - rest_rate.get(load.coordinate, 0))
    isotropic = sum((-c_m * lk.mass * (lk.a.T * lk.w)[0] for lk in kin.links), sp.Integer(0))
    return -(power - isotropic)
