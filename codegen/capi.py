"""The C API for controller loops, ``<name>_api.h`` and ``<name>_api.c``, written from the manifest.

A controller (or a simulator such as the FMU of ``werofi_cg.fmu``) holds one handle per
fish and calls ``model_new``, ``set_param`` / ``set_gait``, ``reset``, ``step``,
``marker``, ``servo`` and ``free`` with plain doubles in SI units: no CasADi type appears
in a signature. Every symbol carries the model's prefix (``werofi_`` for the library
fish), every macro its upper-case form. The names, units, defaults and lower bounds of
the parameters, and the states' names and units, are written from the manifest that
``python -m codegen`` writes beside the code, so they cannot drift from the model.

The calls do exactly what the Python runtime does (``model/simulation.py``):
``set_gait`` sets nu1 = nu2 = f, gamma_i = gamma_ref_i * a / a_ref and b1 = b2 = b as
``experiment_params``; ``reset`` is ``initial_state`` (at rest, the CPG at zero, Phi at
its rest angle beta_2(0)/2); ``step`` is one call of the generated RK4 step, the very call
``<prefix>simulate`` makes, so a track stepped here equals the runtime's to the last bit.
A value is refused where the runtime refuses it (``CompiledModel.params``: not finite,
or below the parameter's minimum).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence

import casadi as ca

from codegen.capi_c import SOURCE

#: The generated functions the API calls (short names, without the prefix).
USED = ("ode", "rk4", "marker", "servo", "shape")

#: The header; capi_c.py holds the source.
HEADER = """\
#ifndef {U}API_H
#define {U}API_H
/* {model}: a C API for controller loops, generated from manifest.json (do not edit).
 *
 * Build: compile {name}.c (CasADi's C; any flags, e.g. -O2) and {name}_api.c, link with -lm.
 * Units: SI throughout (m, s, rad, N m, W); angles in radians, positive counter-clockwise.
 * Frames: x, y are world coordinates; the fish swims toward -X_0 of its head frame, so at
 *   heading Theta it travels along (-cos Theta, -sin Theta).
 * Errors: every int function returns {U}OK (0) or a negative {U}ERR_* code and then
 *   leaves the model as it was; nothing here exits, prints or allocates after model_new.
 * Threads: no global state. Each handle owns its parameters, state and work area, so
 *   threads may step their own handles at the same time; one handle is not to be used by
 *   two threads at once.
 */
#ifdef __cplusplus
extern "C" {{
#endif

#define {U}N_STATES {nx}
#define {U}N_PARAMS {np}

enum {{
    {U}OK = 0,
    {U}ERR_NULL = -1,     /* a NULL handle or output pointer */
    {U}ERR_NAME = -2,     /* no parameter of that name (or index) */
    {U}ERR_RANGE = -3,    /* a value not finite, or outside the bounds documented below */
    {U}ERR_DIVERGED = -4, /* the step's state is not finite: the step is too large for the dynamics */
    {U}ERR_EVAL = -5      /* a generated function reported a failure */
}};

typedef struct {P}model {P}model;

/* Parameters, in the order of the parameter vector: index, name [unit], default; lower bound.
 * There are no upper bounds in the model itself; outside the operating ranges of
 * docs/model.md the model is extrapolated.
{param_doc}
 */

/* States, in the order of the state vector: index, name [unit].
{state_doc}
 */

/* A new model at the default parameters, reset(0, 0, 0); NULL when out of memory. */
{P}model *{P}model_new(void);
/* Frees the model (NULL is accepted). */
void {P}free({P}model *m);

/* Set or read one parameter by its name above; {U}ERR_NAME, {U}ERR_RANGE. */
int {P}set_param({P}model *m, const char *name, double value);
int {P}get_param(const {P}model *m, const char *name, double *value);

/* The gait: swing frequency f > 0 [Hz], commanded tail-tip amplitude a > 0 [m] (head frame),
 * CPG bias b [rad] (b > 0 turns the fish clockwise: Theta decreases). Sets nu1 = nu2 = f,
 * gamma_i = gamma_ref_i a / a_ref (gamma_ref = ({gamma_ref}), a_ref = {a_ref} m) and b1 = b2 = b.
 * It changes parameters only: the CPG's state goes on, so a controller may change the gait
 * between steps. */
int {P}set_gait({P}model *m, double frequency_hz, double amplitude_m, double bias_rad);

/* At rest at time 0: heading Theta [rad], the nose O_0 (head frame origin) at (x, y) [m],
 * every rate zero, the CPG at zero, Phi at its rest angle beta_2(0)/2. */
int {P}reset({P}model *m, double heading_rad, double x_m, double y_m);

/* One classical Runge-Kutta step of h > 0 seconds of the whole state (the CPG included).
 * The fish needs small steps: 1/300 s holds the marker within 0.1 mm over 10 s at 2 Hz. */
int {P}step({P}model *m, double h_s);

/* The marker (tracked point, parameters marker_x, marker_y in the head frame): world
 * position [m] and velocity [m/s]. Either pointer may be NULL. */
int {P}marker({P}model *m, double pos[2], double vel[2]);

/* The servos at the current state: reel torques tau1, tau2 [N m] and mechanical powers
 * P1, P2 [W] (positive: the servo does work on the wires). Either pointer may be NULL. */
int {P}servo({P}model *m, double tau[2], double power[2]);

/* Lower level, for simulators: the time since reset [s], the state vector, dx/dt. */
double {P}time(const {P}model *m);
int {P}get_state(const {P}model *m, double x[{U}N_STATES]);
int {P}set_state({P}model *m, const double x[{U}N_STATES]);
int {P}derivatives({P}model *m, double xdot[{U}N_STATES]);

/* The parameter table by index (0 .. {U}N_PARAMS - 1): its index for a name
 * ({U}ERR_NAME if none), name, unit, default and lower bound; NULL or NaN out of range. */
int {P}param_index(const char *name);
const char *{P}param_name(int index);
const char *{P}param_unit(int index);
double {P}param_default(int index);
double {P}param_min(int index);
int {P}set_param_at({P}model *m, int index, double value);
/* The whole parameter vector ({U}N_PARAMS doubles, in the order above), read only. */
const double *{P}params(const {P}model *m);
const char *{P}state_name(int index);
const char *{P}state_unit(int index);

/* A sentence for an error code. */
const char *{P}strerror(int code);

#ifdef __cplusplus
}}
#endif
#endif
"""


def _c_string(text: str) -> str:
    return '"' + text.replace("\\", "\\\\").replace('"', '\\"') + '"'


def _c_double(value: float) -> str:
    if math.isinf(value):
        return "-INFINITY" if value < 0 else "INFINITY"
    return repr(float(value))


def _minimum(row: Mapping[str, object]) -> float:
    v = row["minimum"]
    return float(v) if v is not None else -math.inf


def state_units(state: Sequence[str]) -> list[str]:
    """Units of the states: positions X, Y in m, every other coordinate (angles, CPG) in rad; d<name> per second."""
    units = []
    for name in state:
        base = name[1:] if name.startswith("d") and name[1:] in state else name
        unit = "m" if base in ("X", "Y") else "rad"
        units.append(unit + "/s" if base != name else unit)
    return units


def sources(manifest: Mapping[str, object], by_name: Mapping[str, ca.Function], name: str) -> tuple[str, str]:
    """(<name>_api.h, <name>_api.c) for the model of ``manifest``, whose generated functions are ``by_name``.

    ``by_name`` maps the short names of ``USED`` to the CasADi functions (for their work sizes).
    """
    prefix = str(manifest["prefix"])
    state = list(manifest["state"])
    units = list(manifest["state_units"])
    params = list(manifest["parameters"])
    index = {row["name"]: i for i, row in enumerate(params)}
    amplitude = manifest["amplitude"]
    used = [by_name[n] for n in USED]
    ids = {
        "P": prefix,
        "U": prefix.upper(),
        "name": name,
        "model": manifest["model"],
        "nx": len(state),
        "np": len(params),
        "a_ref": repr(float(amplitude["a_ref"])),
        "gamma_ref": ", ".join(repr(float(g)) for g in amplitude["gamma_ref"]),
    }
    param_doc = "\n".join(
        f" *  {i:2d} {row['name']} [{row['unit']}] {row['default']!r}; "
        + (f">= {_minimum(row):g}" if math.isfinite(_minimum(row)) else "any finite value")
        + f": {row['description']}"
        for i, row in enumerate(params)
    )
    state_doc = "\n".join(f" *  {i:2d} {s} [{u}]" for i, (s, u) in enumerate(zip(state, units)))
    header = HEADER.format(**ids, param_doc=param_doc, state_doc=state_doc)
    rows = ",\n".join(
        f"    {{{_c_string(row['name'])}, {_c_string(row['unit'])}, {_c_double(float(row['default']))}, "
        f"{_c_double(_minimum(row))}}}"
        for row in params
    )
    source = SOURCE.format(
        **ids,
        sz_arg=max(max(f.sz_arg() for f in used), 1),
        sz_res=max(max(f.sz_res() for f in used), 1),
        sz_iw=max(max(f.sz_iw() for f in used), 1),
        sz_w=max(max(f.sz_w() for f in used), 1),
        **{f"i_{s.lower()}": state.index(s) for s in ("Theta", "Phi", "X", "Y")},
        **{f"i_{p}": index[p] for p in ("nu1", "nu2", "gamma1", "gamma2", "b1", "b2")},
        param_rows=rows,
        state_names=", ".join(_c_string(s) for s in state),
        state_units=", ".join(_c_string(u) for u in units),
    )
    return header, source
