"""Forward sensitivities of the simulation, for the identification's Jacobians.

The fit needs d(marker track)/d(theta) for the free parameters: hydrodynamic and effect
parameters, and the assumptions a fit may revisit (docs/model.md, Assumptions: the wire
gains k1, k2 and the marker's place marker_x, marker_y), ``SENSITIVITY_GROUPS``.
Two facts make that cheap:

- the CPG state x[8:] depends on none of them, so only the mechanical state
  x[:8] = (q, dq) carries a sensitivity: S = dx[:8]/dtheta is 8 x K;
  (the assumptions enter the start state too: Phi(0) = beta_2(0)/2 depends on k, X(0) and
  Y(0) on the marker when the swim is placed by its first tracked point, so their S starts
  at d x0[:8]/dtheta, which werofi_cg.model.start_sensitivity gives; S0 is an input of the
  loop for that);
- the derivative of the discrete RK4 map is RK4 applied to the variational equation
  with each stage's own Jacobian, so integrating (x, S) stage by stage with the tangent
  of ``ode`` is the exact derivative of the simulation the fit compares.

``ode_tangent`` is the right-hand side and its directional derivative along one seed
(S, P) = (dx[:8], dp[idx]); ``sensitivity_c`` prints it with K directions side by side,
so each stage's trigonometry, mass matrix and factorization are shared by all K.
``marker_tangent`` does the same for the marker's position, velocity and speed.
csim.py wraps them in the RK4 loop ``werofi_simulate_sens``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import casadi as ca

from codegen.sensitivity_c import Lanes, Signature, emit

#: Parameters the identification may free: their sensitivities are generated. "drive" (k1, k2)
#: and "marker" (marker_x, marker_y) are the assumptions wire_gain and marker_offset.
SENSITIVITY_GROUPS = ("hydro", "effect", "drive", "marker")
#: Directions per pass: eight covers the paper's parameters in one sweep.
LANES = 8
#: The mechanical state (q, dq) carries the sensitivities; the CPG's does not depend on them.
N_MECH = 8
#: Variants of the stage function: plain C for any compiler; AVX2 and AVX-512 vectors on
#: x86-64 with GCC/Clang, chosen at run time (csim.py), where the default target's SSE2
#: takes 2x (AVX2) and 2.6x (AVX-512) as long. No contraction into FMA: the states must
#: stay rk4's to the last bit.
VARIANTS = {
    "base": (Lanes(LANES), ""),
    "avx2": (Lanes(LANES, 4, "werofi_v4"), '__attribute__((target("avx2") WEROFI_NO_CONTRACT))'),
    "avx512": (Lanes(LANES, 8, "werofi_v8"), '__attribute__((target("avx512f") WEROFI_NO_CONTRACT))'),
}


@dataclass(frozen=True)
class Sensitivity:
    """The generated sensitivity code and what the runtime must know to call it."""

    parameters: tuple[int, ...]  # indices into p of the parameters a direction may move
    lanes: int
    n_mech: int
    stage_c: dict[str, str]  # variant -> static C werofi_sens_ode_<variant>(x, p, S, P, xdot, Sdot)
    marker_c: str  # static C werofi_sens_marker(x, p, S, P, pos, dpos, vel, dvel, speed, dspeed)


def parameter_indices(groups: Sequence[str], ode: ca.Function | None = None) -> tuple[int, ...]:
    """Indices (into p) of the parameters whose group may be identified, and (given ``ode``)
    on which the CPG does not depend: a user's effect that moved the CPG would need the whole
    state's sensitivity, so its parameters get none and the fit differentiates them by CasADi."""
    idx = tuple(i for i, g in enumerate(groups) if g in SENSITIVITY_GROUPS)
    if ode is None:
        return idx
    x, p = ca.SX.sym("x", ode.nnz_in(0)), ca.SX.sym("p", ode.nnz_in(1))
    cpg = ode(x, p)[N_MECH:]
    return tuple(i for i in idx if not ca.depends_on(cpg, p[i]))


def _seeded(f: ca.Function, idx: Sequence[int]) -> tuple[ca.SX, ca.SX, ca.SX, ca.SX, ca.SX, ca.SX]:
    """Symbols x, p, S, P and the seed pair (where, direction) for jtimes."""
    x, p = ca.SX.sym("x", f.nnz_in(0)), ca.SX.sym("p", f.nnz_in(1))
    s, q = ca.SX.sym("S", N_MECH), ca.SX.sym("P", len(idx))
    return x, p, s, q, ca.vertcat(x[:N_MECH], p[list(idx)]), ca.vertcat(s, q)


def ode_tangent(ode: ca.Function, idx: Sequence[int]) -> ca.Function:
    """(x, p, S, P) -> (xdot, Sdot): ``ode`` and its derivative along (dx[:8], dp[idx]) = (S, P).

    Refuses a model whose CPG would depend on (q, dq) or on a parameter of ``idx``
    (``parameter_indices`` leaves those out): its sensitivity would need the whole state.
    """
    x, p, s, q, at, seed = _seeded(ode, idx)
    xdot = ode(x, p)
    if ca.depends_on(xdot[N_MECH:], at):
        raise ValueError("the CPG right-hand side depends on the mechanical state or an identified parameter")
    sdot = ca.jtimes(xdot[:N_MECH], at, seed)
    return ca.Function("ode_tangent", [x, p, s, q], [xdot, ca.densify(sdot)], {"cse": True})


def marker_tangent(marker: ca.Function, idx: Sequence[int]) -> ca.Function:
    """(x, p, S, P) -> (pos, dpos, vel, dvel, speed, dspeed): the marker and its derivative along (S, P)."""
    x, p, s, q, at, seed = _seeded(marker, idx)
    outs = []
    for e in marker(x, p):
        outs += [ca.densify(e), ca.densify(ca.jtimes(e, at, seed))]
    return ca.Function("marker_tangent", [x, p, s, q], outs, {"cse": True})


def generate(ode: ca.Function, marker: ca.Function, groups: Sequence[str]) -> Sensitivity:
    """The C of the stage and marker sensitivities for the parameters of ``groups`` (one entry per p)."""
    idx = parameter_indices(groups, ode)
    stage = ode_tangent(ode, idx)
    stage_c = {}
    for variant, (lanes, attribute) in VARIANTS.items():
        sig = Signature(
            f"werofi_sens_ode_{variant}",
            ("x", "p", "S", "P"),
            ("xdot", "Sdot"),
            tangent_in=frozenset({2, 3}),
            tangent_out=frozenset({1}),
        )
        stage_c[variant] = emit(stage, sig, lanes, attribute)
    marker_sig = Signature(
        "werofi_sens_marker",
        ("x", "p", "S", "P"),
        ("pos", "dpos", "vel", "dvel", "speed", "dspeed"),
        tangent_in=frozenset({2, 3}),
        tangent_out=frozenset({1, 3, 5}),
    )
    marker_c = emit(marker_tangent(marker, idx), marker_sig, Lanes(LANES))
    return Sensitivity(idx, LANES, N_MECH, stage_c, marker_c)
