"""Named CasADi functions of the derived model, and the C code CasADi writes.

Every function takes the state ``x`` (``parameters.state_names``: 14 for WE-Rofi, 2n + 6
for a fish of n coordinates, one more with a sine-driven servo) and the parameter vector
``p`` (``parameters.layout``); the layout is written to the manifest next to the code.
The shapes below are WE-Rofi's (4 coordinates q, 2 inputs beta, 2 servos). Each is named ``<prefix><name>`` in the C
(``werofi_casadi_ode`` for the library fish: the model's prefix and ``casadi_``, CasADi's
calling convention, apart from the C API's ``werofi_marker``), so that two generated
models link into one program; the names below are without the prefix.

    ode(x, p) -> xdot                         right-hand side, dx/dt
    eom(x, p) -> M (4x4), F (4)               Lagrange's equations M ddq = F in q = (X, Y, Theta, Phi)
    marker(x, p) -> pos (2), vel (2), speed   the tracked point, world frame
    energy(x, p) -> T, V                      kinetic (physical masses) and spring energy
    momentum(x, p) -> P (2), H                linear momentum (world), angular momentum about the CM
    shape(x, p) -> A (2), beta (2), tip (2)   servo (reel) angles, joint inputs (arc angles), tail tip
                                              in the head frame
    servo(x, p) -> Q_beta (2), tau (2), P (2), A (2), dA (2), P_water
                                              inverse dynamics of the servos along the state (servo.py):
                                              generalized forces on the joint inputs, servo torques and
                                              powers, servo angles and rates, the power the water takes
    servo_map256(x (14x256), p) -> the same, one column per state (a swim in chunks)
    marker_map256(x (14x256), p) -> pos, vel, speed of the marker, one column per state
    rk4(x, p, h) -> xf                        one classical Runge-Kutta step of size h
    fwd1_, fwd8_, adj1_ + rk4, marker        their forward (1 and 8 directions) and adjoint derivatives
    fwd1_ode, fwd1_servo                     forward derivatives of ode and servo (directional
                                              derivatives of an FMU: exact, one call per seed)
    frames(x, p) -> origin, axis              every link's start joint and axis in the world (frames.py)

CasADi names a derivative ``fwd1_<function>``; here it is ``<prefix>fwd1_<name>``, so that
it too starts with the prefix. The manifest records CasADi's own name beside it
(``casadi_name``): the runtime's build restores it, because CasADi's ``external`` looks
a function's derivatives up by that name.

``csim.py`` adds ``<prefix>simulate``, a plain C loop of ``rk4`` steps: one C call
runs one experiment of any length.

The 4x4 system is solved numerically in the generated code (an unrolled
LDL^T factorization of the symmetric head-frame mass matrix), never inverted
symbolically.
"""

from __future__ import annotations

import casadi as ca
import sympy as sp

from codegen.actuation import servo_torques
from codegen.derive import Model
from codegen.frames import frames_function
from codegen.servo import servo_terms
from codegen.to_casadi import Translator, translate_cse

#: States per call of ``servo_map<n>``: large enough that the call's overhead vanishes.
SERVO_CHUNK = 256


def ldl_solve(m: ca.SX, f: ca.SX) -> ca.SX:
    """Solve m z = f for a small symmetric positive-definite m: unrolled LDL^T, one division per pivot."""
    n = m.shape[0]
    low = [[None] * n for _ in range(n)]
    d, inv = [None] * n, [None] * n
    for j in range(n):
        d[j] = m[j, j] - sum((low[j][k] ** 2 * d[k] for k in range(j)), ca.SX(0))
        inv[j] = 1 / d[j]
        for i in range(j + 1, n):
            acc = m[i, j] - sum((low[i][k] * low[j][k] * d[k] for k in range(j)), ca.SX(0))
            low[i][j] = acc * inv[j]
    y = [None] * n
    for i in range(n):
        y[i] = f[i] - sum((low[i][k] * y[k] for k in range(i)), ca.SX(0))
    z = [None] * n
    for i in reversed(range(n)):
        z[i] = y[i] * inv[i] - sum((low[k][i] * z[k] for k in range(i + 1, n)), ca.SX(0))
    return ca.vertcat(*z)


def servo_functions(
    model: Model, tr: Translator, x: ca.SX, p: ca.SX, z: ca.SX, prefix: str
) -> tuple[ca.Function, ca.Function]:
    """``servo(x, p)``, the wires' inverse dynamics at the accelerations ``z`` that M z = F gives, and its map.

    Q_beta is linear in z, so binding z's symbols to the solved SX evaluates the beta
    equations along the model's own motion; nothing but (x, p) goes in. Its own CSE
    symbols (``_srv``) keep it apart from the cached M, F subexpressions. The map runs
    SERVO_CHUNK states (columns of x, one p) in one C loop, so a swim's power is
    evaluated chunk by chunk without a call per sample.
    """
    terms = servo_terms(model)
    for sym, value in zip(terms.unknowns, ca.vertsplit(z)):
        tr.env[sym] = value
    exprs = [*terms.q_beta, *terms.reel, *terms.reel_rate, terms.water_power]
    reps, reduced = sp.cse(exprs, symbols=sp.numbered_symbols("_srv"), order="canonical")
    for sym, sub in reps:
        tr.bind(sym, sub)
    values = [tr(e) for e in reduced]
    n_in, n_servo = len(terms.q_beta), len(terms.reel)
    q, angle = values[:n_in], values[n_in : n_in + n_servo]
    rate, water = values[n_in + n_servo : n_in + 2 * n_servo], values[-1]
    forces = dict(zip(model.chain.prescribed_inputs, q))
    tau = ca.vertcat(*servo_torques(model.chain, forces, lambda gain: p[model.p.index(sp.Symbol(gain))]))
    da = ca.vertcat(*rate)
    outputs = [ca.vertcat(*q), tau, tau * da, ca.vertcat(*angle), da, water]
    names = ["Q_beta", "tau", "P", "A", "dA", "P_water"]
    servo = ca.Function(f"{prefix}servo", [x, p], outputs, ["x", "p"], names, {"cse": True})
    return servo, servo.map(f"{prefix}servo_map{SERVO_CHUNK}", "serial", SERVO_CHUNK, [1], [])


def renamed(f: ca.Function, name: str) -> ca.Function:
    """``f`` under another name (CasADi's derivatives come named ``fwd1_<f>``): the same graph, or a call of it."""
    args = f.sx_in() if f.is_a("SXFunction") else f.mx_in()
    return ca.Function(name, args, f.call(args), f.name_in(), f.name_out())


def derivatives(f: ca.Function, short: str, prefix: str, kinds: tuple[str, ...]) -> list[ca.Function]:
    """The derivatives ``kinds`` ("fwd1", "fwd8", "adj1") of ``f``, named ``<prefix><kind>_<short>``."""
    made = {"fwd1": lambda: f.forward(1), "fwd8": lambda: f.forward(8), "adj1": lambda: f.reverse(1)}
    return [renamed(made[k](), f"{prefix}{k}_{short}") for k in kinds]


def functions(model: Model, prefix: str = "") -> tuple[list[ca.Function], dict[str, int]]:
    """All generated functions, each named ``prefix`` + its name, and operation counts for the report."""
    x = ca.SX.sym("x", len(model.x))
    p = ca.SX.sym("p", len(model.p))
    env = {s: x[i] for i, s in enumerate(model.x)} | {s: p[i] for i, s in enumerate(model.p)}
    tr = Translator(env)
    for sym, expr in model.definitions:
        tr.bind(sym, expr)

    n = model.mass.shape[0]
    upper = [model.mass[i, j] for i in range(n) for j in range(i, n)]
    sx, sympy_ops = translate_cse(tr, upper + list(model.force) + list(model.cpg_rhs))
    mass = ca.SX(n, n)
    k = 0
    for i in range(n):
        for j in range(i, n):
            mass[i, j] = mass[j, i] = sx[k]
            k += 1
    force = ca.vertcat(*sx[k : k + n])
    cpg_rhs = ca.vertcat(*sx[k + n :])
    z = ldl_solve(mass, force)
    c, s = ca.cos(x[2]), ca.sin(x[2])
    ddq = ca.vertcat(c * z[0] - s * z[1], s * z[0] + c * z[1], *(z[i] for i in range(2, n)))
    xdot = ca.vertcat(x[n : 2 * n], ddq, cpg_rhs)
    opts = {"cse": True}
    ode = ca.Function(f"{prefix}ode", [x, p], [xdot], ["x", "p"], ["xdot"], opts)

    rot_t = ca.SX.eye(n)
    rot_t[0, 0], rot_t[0, 1], rot_t[1, 0], rot_t[1, 1] = c, -s, s, c
    eom = ca.Function(f"{prefix}eom", [x, p], [rot_t @ mass @ rot_t.T, rot_t @ force], ["x", "p"], ["M", "F"], opts)

    pos, vel = [tr(e) for e in model.marker_pos], [tr(e) for e in model.marker_vel]
    vel = ca.vertcat(*vel)
    marker = ca.Function(
        f"{prefix}marker", [x, p], [ca.vertcat(*pos), vel, ca.norm_2(vel)], ["x", "p"], ["pos", "vel", "speed"], opts
    )
    energy = ca.Function(
        f"{prefix}energy", [x, p], [tr(model.kinetic), tr(model.potential)], ["x", "p"], ["T", "V"], opts
    )
    mom_h = [tr(e) for e in model.momentum_head]
    mom = ca.vertcat(c * mom_h[0] - s * mom_h[1], s * mom_h[0] + c * mom_h[1])
    momentum = ca.Function(f"{prefix}momentum", [x, p], [mom, tr(model.angular_momentum)], ["x", "p"], ["P", "H"], opts)
    inputs = set(model.chain.prescribed_inputs)
    beta = [tr(sym) for sym, _ in model.definitions if sym.name in inputs]
    shape = ca.Function(
        f"{prefix}shape",
        [x, p],
        [
            ca.vertcat(*[tr(a) for a in model.reel]),
            ca.vertcat(*beta),
            ca.vertcat(*[tr(e) for e in model.tail_tip_head]),
        ],
        ["x", "p"],
        ["A", "beta", "tip"],
        opts,
    )
    servo, servo_map = servo_functions(model, tr, x, p, z, prefix)

    # RK4 in MX calls ode four times, so the C holds ode (and its derivatives) once.
    xm, pm, hm = ca.MX.sym("x", x.shape[0]), ca.MX.sym("p", p.shape[0]), ca.MX.sym("h")
    k1 = ode(xm, pm)
    k2 = ode(xm + hm / 2 * k1, pm)
    k3 = ode(xm + hm / 2 * k2, pm)
    k4 = ode(xm + hm * k3, pm)
    rk4 = ca.Function(
        f"{prefix}rk4", [xm, pm, hm], [xm + hm / 6 * (k1 + 2 * k2 + 2 * k3 + k4)], ["x", "p", "h"], ["xf"]
    )
    counts = {"sympy_ops_M_F": sympy_ops, "ode_instructions": ode.n_instructions(), "ode_nodes": ode.n_nodes()}
    # Derivatives for CasADi's AD through the compiled code (identification, sensitivities):
    # an external function finds fwd<n>_<name> and adj1_<name> in the library and batches
    # n directions by the largest available n (8 covers the baseline parameters in one pass).
    derivs = [
        g for f, n in ((rk4, "rk4"), (marker, "marker")) for g in derivatives(f, n, prefix, ("fwd1", "fwd8", "adj1"))
    ]
    # The ODE's and the servo's own: exact directional derivatives for an FMU (werofi_cg.fmu).
    derivs += [g for f, n in ((ode, "ode"), (servo, "servo")) for g in derivatives(f, n, prefix, ("fwd1",))]
    # The marker over a chunk of states in one C loop: a swim's track costs no call per sample.
    marker_map = marker.map(f"{prefix}marker_map{SERVO_CHUNK}", "serial", SERVO_CHUNK, [1], [])
    frames = frames_function(model, tr, x, p, f"{prefix}frames")  # every link's world frame (frames.py)
    return [ode, eom, marker, energy, momentum, shape, servo, servo_map, marker_map, rk4, *derivs, frames], counts
