"""From the commands to the joints and back: servo angles, joint inputs, and the servos' torques.

Forward (SymPy, with two time derivatives each): every servo's angle phi_s from its drive,

    cpg:   phi_s = g_s * phi_Di        (phi_Di the reel angle of oscillator i, cpg.py, with the
                                         servo effects' lags and gains; g_s a drive gain, 1 if none)
    sine:  phi_s = a sin(xi0 + phase) + bias,   dxi0/dt = 2 pi nu1  (the state xi0, from 0)
    hold:  phi_s = angle                (a constant: the servo carries a torque, does no work)

then every joint input: a servo joint's angle is its servo's angle; an arc's central angle
follows from the wire that ends on it, sum_{arcs it spans} beta = k_w phi_s (Eq. 2-3), solved
arc by arc in chain order (each wire's other arcs come before its last). WE-Rofi's
beta_1 = k1 A_1, beta_2 = k2 A_2 - beta_1 is the case of two wires, the second along both arcs.

Back (any arithmetic, here CasADi's): the servo torques from the generalized forces Q_j the
joints need (servo.py), by virtual work, Q . dinput = tau . dphi. A servo joint's torque is
its Q. A wire's tension t_w (its torque over k_w) satisfies Q_j = sum_{wires along arc j} t_w;
back-substituted from the last arc, t_w = Q_{its last arc} - sum of the later wires' tensions
along it, and tau_w = k_w t_w: WE-Rofi's tau_D1 = k1 (Q_beta1 - Q_beta2), tau_D2 = k2 Q_beta2.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import sympy as sp

from codegen.chain import ArcJoint, Chain, CpgDrive, PrescribedJoint, SineDrive
from codegen.cpg import cpg


@dataclass(frozen=True)
class Actuation:
    """The command side of the model in SymPy: servo angles, joint inputs, the CPG's terms."""

    servo_angles: tuple[tuple[sp.Expr, sp.Expr, sp.Expr], ...]  # per servo: (phi, dphi, ddphi)
    inputs: dict[str, tuple[sp.Expr, sp.Expr, sp.Expr]]  # joint input -> (value, rate, acceleration)
    definitions: tuple[tuple[sp.Symbol, sp.Expr], ...]  # the CPG's named rates and gains
    rhs: tuple[sp.Expr, ...]  # d/dt of the CPG state (and of the sine clock)


def actuation(
    chain: Chain,
    state: dict[str, sp.Symbol],
    p: dict[str, sp.Symbol],
    lags: tuple[sp.Expr, ...],
    gains: tuple[tuple[sp.Expr, sp.Expr], ...] | None = None,
) -> Actuation:
    """Servo angles and joint inputs of ``chain`` from the CPG (``lags``, ``gains``: the servo effects')."""
    terms = cpg(state, p, lags, gains)
    angles = []
    for servo in chain.servos:
        drive = servo.drive
        if isinstance(drive, CpgDrive):
            reel = terms.reel[drive.oscillator - 1]
            angles.append(reel if drive.gain is None else tuple(p[drive.gain] * e for e in reel))
        elif isinstance(drive, SineDrive):
            phase, rate = state["xi0"] + sp.Float(drive.phase), 2 * sp.pi * p["nu1"]
            a = sp.Float(drive.amplitude)
            angles.append(
                (a * sp.sin(phase) + sp.Float(drive.bias), a * rate * sp.cos(phase), -a * rate**2 * sp.sin(phase))
            )
        else:
            angles.append((sp.Float(drive.angle), sp.Integer(0), sp.Integer(0)))
    by_servo = {s.name: a for s, a in zip(chain.servos, angles)}
    inputs: dict[str, tuple[sp.Expr, sp.Expr, sp.Expr]] = {}
    wires = {w.spans[-1]: w for w in chain.wires}
    for link in chain.links:
        joint = link.joint
        if isinstance(joint, PrescribedJoint):
            inputs[joint.angle] = by_servo[joint.servo]
        elif isinstance(joint, ArcJoint):
            wire = wires[joint.beta]
            values = []
            for k in range(3):
                v = p[wire.gain] * by_servo[wire.servo][k]
                for other in wire.spans[:-1]:
                    v = v - inputs[other][k]
                values.append(v)
            inputs[joint.beta] = (values[0], values[1], values[2])
    rhs = terms.rhs + ((2 * sp.pi * p["nu1"],) if chain.has_sine else ())
    return Actuation(tuple(angles), inputs, terms.definitions, rhs)


def servo_torques(chain: Chain, forces: dict[str, Any], gain: Callable[[str], Any]) -> list[Any]:
    """The servos' torques (chain.servos order) from the joints' generalized forces ``forces`` (by input).

    ``gain(name)`` is the value of a drive gain; the arithmetic is whatever the values are
    (CasADi SX in emit.py). See the module docstring for the rule.
    """
    tension: dict[str, Any] = {}
    arcs = [lk.joint.beta for lk in chain.links if isinstance(lk.joint, ArcJoint)]
    ending = {w.spans[-1]: w for w in chain.wires}
    for beta in reversed(arcs):
        t = forces[beta]
        for later in chain.wires:
            if later is not ending[beta] and beta in later.spans and later.name in tension:
                t = t - tension[later.name]
        tension[ending[beta].name] = t
    direct = {lk.joint.servo: lk.joint.angle for lk in chain.links if isinstance(lk.joint, PrescribedJoint)}
    by_servo = {w.servo: w for w in chain.wires}
    out = []
    for servo in chain.servos:
        if servo.name in direct:
            out.append(forces[direct[servo.name]])
        else:
            wire = by_servo[servo.name]
            out.append(gain(wire.gain) * tension[wire.name])
    return out
