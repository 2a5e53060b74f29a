"""Each link's frame in the world, and its tangent: what any point rigid on a link needs.

A point fixed in link i at coordinates a = (a_x, a_y) of the link's frame C_i (docs/model.md,
Bodies: X_i from the start joint J_i toward the tail) is, in the world,

    r = P_i + R(theta_i) a = origin_i + a_x e_i + a_y S e_i,     e_i = (cos theta_i, sin theta_i),

with S the 90-degree turn. So one generated function serves every such point, whatever the
user tracks: the world position P_i of each joint J_i and the unit axis e_i of each link,

    frames(x, p) -> origin (2 n_links: P_0x, P_0y, P_1x, ...), axis (2 n_links: e_0x, e_0y, ...)

and its derivative along a sensitivity seed (S, P) = (d x[:n_mech], d p[idx]), printed like the
marker's (sensitivity_c.py: K directions side by side) inside the loop

    <prefix>frames_sens(n, xs, Ss, p, P, origin, dorigin, axis, daxis)

of <name>_sim.c. The runtime (werofi_cg.model.points) forms r and dr/dtheta = dorigin_i +
a_x de_i + a_y S de_i from them; a point on an arc's chord (links 1, 2 of WE-Rofi) would move
along the arc as it bends, so the manifest lists which links are rigid (``frame_block``).

The link frames are those of the derivation (kinematics.py: head-frame joint positions and
phasors, bound to x and p by ``Model.definitions``), turned to the world by R(Theta).
"""

from __future__ import annotations

from collections.abc import Sequence

import casadi as ca

from codegen.chain import ArcJoint, Chain
from codegen.derive import Model
from codegen.kinematics import chain_kinematics
from codegen.sensitivity_c import Lanes, Signature, emit
from codegen.to_casadi import Translator

#: The loop's name after the prefix, as the manifest's ``loops`` records it.
LOOP_NAME = "frames_sens"


def frames_function(model: Model, tr: Translator, x: ca.SX, p: ca.SX, name: str) -> ca.Function:
    """``frames(x, p) -> origin, axis`` (module docstring), named ``name``; ``tr`` holds the model's definitions."""
    kin = chain_kinematics(model.chain)  # the same symbols as the derivation's: bound in tr
    theta = x[list(map(str, model.x)).index("Theta")]
    c, s = ca.cos(theta), ca.sin(theta)
    o_x, o_y = x[list(map(str, model.x)).index("X")], x[list(map(str, model.x)).index("Y")]
    origin, axis = [], []
    for lk in kin.links:
        hx, hy = tr(lk.start[0]), tr(lk.start[1])
        ex, ey = tr(lk.cos_psi), tr(lk.sin_psi)
        origin += [o_x + c * hx - s * hy, o_y + s * hx + c * hy]
        axis += [c * ex - s * ey, s * ex + c * ey]
    return ca.Function(name, [x, p], [ca.vertcat(*origin), ca.vertcat(*axis)], ["x", "p"], ["origin", "axis"])


def frames_tangent(frames: ca.Function, idx: Sequence[int], n_mech: int) -> ca.Function:
    """(x, p, S, P) -> (origin, dorigin, axis, daxis): the frames and their derivative along (S, P)."""
    x, p = ca.SX.sym("x", frames.nnz_in(0)), ca.SX.sym("p", frames.nnz_in(1))
    s, q = ca.SX.sym("S", n_mech), ca.SX.sym("P", len(idx))
    at, seed = ca.vertcat(x[:n_mech], p[list(idx)]), ca.vertcat(s, q)
    outs = []
    for e in frames(x, p):
        outs += [ca.densify(e), ca.densify(ca.jtimes(e, at, seed))]
    return ca.Function("frames_tangent", [x, p, s, q], outs, {"cse": True})


HEADER = """
/* Each link's frame in the world (frames(x, p)) and its sensitivities at n states xs (n x
 * {U}NX) with sensitivities Ss (n blocks of {U}SENS_NX x {U}SENS_K, as above):
 * origin, axis (n x {n2}: joint J_i at [2i, 2i+1], link axis e_i = (cos, sin) theta_i likewise),
 * dorigin, daxis (n x {n2} x {U}SENS_K). A point at (a_x, a_y) in link i's frame is
 * origin_i + a_x e_i + a_y (-e_iy, e_ix). */
void {P}frames_sens(long n, const double *xs, const double *Ss, const double *p, const double *P, double *origin,
                        double *dorigin, double *axis, double *daxis);
"""

SOURCE = """
{static}
void {P}frames_sens(long n, const double *xs, const double *Ss, const double *p, const double *P, double *origin,
                        double *dorigin, double *axis, double *daxis) {{
    enum {{ K = {U}SENS_K, NS = {U}SENS_NX * {U}SENS_K, N2 = {n2} }};
    for (long i = 0; i < n; ++i) {{
        werofi_sens_frames(xs + i * {U}NX, p, Ss + i * NS, P, origin + N2 * i, dorigin + N2 * K * i, axis + N2 * i,
                           daxis + N2 * K * i);
    }}
}}
"""


def frames_sources(frames: ca.Function, idx: Sequence[int], lanes: int, n_mech: int, prefix: str) -> tuple[str, str]:
    """(declaration for <name>_sim.h, definition for <name>_sim.c) of ``<prefix>frames_sens``."""
    sig = Signature(
        "werofi_sens_frames",
        ("x", "p", "S", "P"),
        ("origin", "dorigin", "axis", "daxis"),
        tangent_in=frozenset({2, 3}),
        tangent_out=frozenset({1, 3}),
    )
    static = emit(frames_tangent(frames, idx, n_mech), sig, Lanes(lanes))
    ids = {"P": prefix, "U": prefix.upper(), "n2": frames.nnz_out(0)}
    return HEADER.format(**ids), SOURCE.format(**ids, static=static)


def frame_block(chain: Chain, prefix: str) -> dict[str, object]:
    """The manifest's ``frames``: the loop, the links in order and which of them are rigid (not an arc's chord)."""
    return {
        "loop": f"{prefix}{LOOP_NAME}(n, xs, Ss, p, P, origin, dorigin, axis, daxis)",
        "links": [lk.name for lk in chain.links],
        "rigid": [i for i, lk in enumerate(chain.links) if not isinstance(lk.joint, ArcJoint)],
    }
