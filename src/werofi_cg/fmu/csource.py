"""The FMU's own C: FMI 2.0's entry points over the generated C API, written from the variable table.

The model-specific part is the API of ``<name>_api.h`` (parameters, gait, reset, RK4 step,
marker, servo, ODE) and three forward derivatives of the generated C (``fwd1_ode``,
``fwd1_marker``, ``fwd1_servo``) for ``fmi2GetDirectionalDerivative``: exact, one call for
all the seeds of a request (the seed vector is the sum of the known directions). This file
adds the FMI state machine, value references, bounds and logging. It includes the FMI 2.0
headers that the importing tool (or ``werofi_cg.fmu`` when it compiles the binary) provides.

Refusals are ``fmi2Error`` with one logged sentence naming the variable, the value and
what was expected; a refused fmi2SetReal changes nothing (all values are checked first).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from werofi_cg.fmu.c_derivatives import DERIVATIVES
from werofi_cg.fmu.c_modes import MODES
from werofi_cg.fmu.variables import GAIT_SET, OUTPUTS, Variable
from werofi_cg.model.compiled import CompiledModel

ROLES = ("state", "derivative", "output", "param", "gait", "calc", "pose", "step")
#: Where each output comes from: (source, row) with the source's code in the C.
SOURCES = {"marker.pos": 0, "marker.speed": 1, "state": 2, "servo.tau": 3, "servo.P": 4}

#: The instance and its values; c_derivatives.py has the directional derivatives, c_modes.py the two kinds.
TEMPLATE = r"""/* {model}: FMI 2.0 model exchange and co-simulation, written by werofi_cg.fmu (do not edit). */
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include "fmi2Functions.h"
#include "{name}.h"
#include "{name}_api.h"

#define GUID "{guid}"
enum {{ NX = {nx}, NP = {np}, NVR = {nvr}, CAN_ME = {can_me}, CAN_CS = {can_cs} }};
enum {{ SZ_ARG = {sz_arg}, SZ_RES = {sz_res}, SZ_IW = {sz_iw}, SZ_W = {sz_w} }};
enum {{ R_STATE, R_DER, R_OUT, R_PARAM, R_GAIT, R_CALC, R_POSE, R_STEP }};
enum {{ O_POS, O_SPEED, O_STATE, O_TAU, O_POWER }};
enum {{ M_INSTANTIATED, M_INIT, M_RUNNING, M_TERMINATED }};
enum {{ I_NU1 = {i_nu1}, I_NU2 = {i_nu2}, I_GAMMA1 = {i_gamma1}, I_GAMMA2 = {i_gamma2}, I_B1 = {i_b1}, I_B2 = {i_b2} }};

static const unsigned char ROLE[NVR] = {{{roles}}};
static const int INDEX[NVR] = {{{indices}}};
static const double VMIN[NVR] = {{{minima}}};
static const double VMAX[NVR] = {{{maxima}}};
static const char *const VNAME[NVR] = {{{names}}};
static const unsigned char OUT_SOURCE[] = {{{out_sources}}};
static const int OUT_ROW[] = {{{out_rows}}};
static const double START_P[NP] = {{{start_p}}};
static const double START_GAIT[3] = {{{start_gait}}}, START_POSE[3] = {{0.0, 0.0, 0.0}}, START_STEP = {start_step};
static const double A_REF = {a_ref}, GAMMA_REF[2] = {{{gamma_ref}}};

typedef struct {{
    {P}model *m;
    fmi2CallbackFunctions cb;
    char name[128];
    fmi2Type type;
    fmi2Boolean logging;
    int mode, placed; /* placed: the state is the start pose's (reset since the last change) */
    double time, gait[3], pose[3], step;
    /* The work area of the derivative functions: one per instance, so instances share nothing. */
    const casadi_real *arg[SZ_ARG];
    casadi_real *res[SZ_RES];
    casadi_int iw[SZ_IW];
    casadi_real w[SZ_W];
}} Instance;

typedef int (*casadi_fn)(const casadi_real **, casadi_real **, casadi_int *, casadi_real *, int);

static fmi2Status refuse(Instance *c, const char *fmt, ...) {{
    if (!c->cb.logger) return fmi2Error;
    char text[512];
    va_list args;
    va_start(args, fmt);
    vsnprintf(text, sizeof(text), fmt, args);
    va_end(args);
    c->cb.logger(c->cb.componentEnvironment, c->name, fmi2Error, "logStatusError", "%s", text);
    return fmi2Error;
}}

static fmi2Status api(Instance *c, int status, const char *what) {{
    return status == {U}OK ? fmi2OK : refuse(c, "%s: %s", what, {P}strerror(status));
}}

static void defaults(Instance *c) {{
    for (int i = 0; i < NP; ++i) {P}set_param_at(c->m, i, START_P[i]);
    memcpy(c->gait, START_GAIT, sizeof(c->gait));
    memcpy(c->pose, START_POSE, sizeof(c->pose));
    c->step = START_STEP;
    c->time = 0.0;
    c->placed = 0;
    c->mode = M_INSTANTIATED;
    {P}set_gait(c->m, c->gait[0], c->gait[1], c->gait[2]);
}}

/* Before the first step the state follows the start pose and the gait (Phi's rest angle). */
static fmi2Status place(Instance *c) {{
    if (c->placed || c->mode == M_RUNNING) return fmi2OK;
    if ({P}reset(c->m, c->pose[0], c->pose[1], c->pose[2]) != {U}OK) return refuse(c, "the start state failed");
    c->placed = 1;
    return fmi2OK;
}}

static Instance *instance(fmi2Component comp) {{ return (Instance *)comp; }}

const char *fmi2GetTypesPlatform(void) {{ return fmi2TypesPlatform; }}
const char *fmi2GetVersion(void) {{ return fmi2Version; }}

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation, const fmi2CallbackFunctions *functions,
                              fmi2Boolean visible, fmi2Boolean loggingOn) {{
    (void)fmuResourceLocation;
    (void)visible;
    if (!functions || !functions->allocateMemory || !functions->freeMemory) return NULL;
    Instance probe = {{0}};
    probe.cb = *functions;
    snprintf(probe.name, sizeof(probe.name), "%s", instanceName ? instanceName : "{model}");
    if (!fmuGUID || strcmp(fmuGUID, GUID)) {{
        refuse(&probe, "fmi2Instantiate: GUID %s is not this FMU's %s", fmuGUID ? fmuGUID : "(null)", GUID);
        return NULL;
    }}
    if ((fmuType == fmi2ModelExchange && !CAN_ME) || (fmuType == fmi2CoSimulation && !CAN_CS)) {{
        refuse(&probe, "fmi2Instantiate: this FMU was built without %s",
               fmuType == fmi2ModelExchange ? "model exchange" : "co-simulation");
        return NULL;
    }}
    Instance *c = functions->allocateMemory(1, sizeof(Instance));
    if (!c) return NULL;
    *c = probe;
    c->type = fmuType;
    c->logging = loggingOn;
    c->m = {P}model_new();
    if (!c->m) {{
        functions->freeMemory(c);
        return NULL;
    }}
    defaults(c);
    return c;
}}

void fmi2FreeInstance(fmi2Component comp) {{
    Instance *c = instance(comp);
    if (!c) return;
    {P}free(c->m);
    c->cb.freeMemory(c);
}}

fmi2Status fmi2SetDebugLogging(fmi2Component comp, fmi2Boolean loggingOn, size_t nCategories,
                               const fmi2String categories[]) {{
    (void)nCategories;
    (void)categories;
    instance(comp)->logging = loggingOn;
    return fmi2OK;
}}

fmi2Status fmi2SetupExperiment(fmi2Component comp, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                               fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime) {{
    (void)toleranceDefined;
    (void)tolerance;
    (void)stopTimeDefined;
    (void)stopTime;
    instance(comp)->time = startTime;
    return fmi2OK;
}}

fmi2Status fmi2EnterInitializationMode(fmi2Component comp) {{
    instance(comp)->mode = M_INIT;
    return fmi2OK;
}}

fmi2Status fmi2ExitInitializationMode(fmi2Component comp) {{
    Instance *c = instance(comp);
    const fmi2Status status = place(c);
    c->mode = M_RUNNING;
    return status;
}}

fmi2Status fmi2Terminate(fmi2Component comp) {{
    instance(comp)->mode = M_TERMINATED;
    return fmi2OK;
}}

fmi2Status fmi2Reset(fmi2Component comp) {{
    defaults(instance(comp));
    return fmi2OK;
}}

static fmi2Status check(Instance *c, fmi2ValueReference vr, fmi2Real v) {{
    if (vr >= NVR) return refuse(c, "fmi2SetReal: no Real with value reference %u", (unsigned)vr);
    const int role = ROLE[vr];
    if (role == R_STATE)
        return refuse(c, "fmi2SetReal: %s is calculated from heading0_rad, x0_m, y0_m and the gait; set those",
                      VNAME[vr]);
    if (role == R_DER || role == R_OUT || role == R_CALC)
        return refuse(c, "fmi2SetReal: %s is calculated by the model, not set", VNAME[vr]);
    if (role == R_POSE && c->mode == M_RUNNING)
        return refuse(c, "fmi2SetReal: %s is fixed after initialization", VNAME[vr]);
    if (!isfinite(v) || v < VMIN[vr] || v > VMAX[vr])
        return refuse(c, "fmi2SetReal: %s = %g is outside its range [%g, %g]", VNAME[vr], v, VMIN[vr], VMAX[vr]);
    return fmi2OK;
}}

fmi2Status fmi2SetReal(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[]) {{
    Instance *c = instance(comp);
    for (size_t i = 0; i < nvr; ++i) {{
        if (check(c, vr[i], value[i]) != fmi2OK) return fmi2Error;
    }}
    for (size_t i = 0; i < nvr; ++i) {{
        const int k = INDEX[vr[i]];
        switch (ROLE[vr[i]]) {{
        case R_PARAM: {P}set_param_at(c->m, k, value[i]); break;
        case R_GAIT: c->gait[k] = value[i]; break;
        case R_POSE: c->pose[k] = value[i]; break;
        default: c->step = value[i]; break;
        }}
        if (ROLE[vr[i]] != R_STEP) c->placed = 0; /* the start state depends on them (Phi's rest angle) */
    }}
    return api(c, {P}set_gait(c->m, c->gait[0], c->gait[1], c->gait[2]), "the gait");
}}

/* Outputs at the current state: marker position, speed, tau, P. */
static fmi2Status outputs(Instance *c, double pos[2], double *speed, double tau[2], double power[2]) {{
    double vel[2];
    if ({P}marker(c->m, pos, vel) != {U}OK || {P}servo(c->m, tau, power) != {U}OK)
        return refuse(c, "the outputs could not be evaluated");
    *speed = sqrt(vel[0] * vel[0] + vel[1] * vel[1]);
    return fmi2OK;
}}

fmi2Status fmi2GetReal(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[]) {{
    Instance *c = instance(comp);
    if (place(c) != fmi2OK) return fmi2Error;
    double x[NX], xdot[NX], pos[2], speed = 0, tau[2], power[2];
    int have_xdot = 0, have_out = 0;
    {P}get_state(c->m, x);
    const double *p = {P}params(c->m);
    for (size_t i = 0; i < nvr; ++i) {{
        if (vr[i] >= NVR) return refuse(c, "fmi2GetReal: no Real with value reference %u", (unsigned)vr[i]);
        const int k = INDEX[vr[i]];
        switch (ROLE[vr[i]]) {{
        case R_STATE: value[i] = x[k]; break;
        case R_DER:
            if (!have_xdot && {P}derivatives(c->m, xdot) != {U}OK) return refuse(c, "the derivatives failed");
            have_xdot = 1;
            value[i] = xdot[k];
            break;
        case R_OUT:
            if (!have_out && outputs(c, pos, &speed, tau, power) != fmi2OK) return fmi2Error;
            have_out = 1;
            switch (OUT_SOURCE[k]) {{
            case O_POS: value[i] = pos[OUT_ROW[k]]; break;
            case O_SPEED: value[i] = speed; break;
            case O_STATE: value[i] = x[OUT_ROW[k]]; break;
            case O_TAU: value[i] = tau[OUT_ROW[k]]; break;
            default: value[i] = power[OUT_ROW[k]]; break;
            }}
            break;
        case R_PARAM:
        case R_CALC: value[i] = p[k]; break;
        case R_GAIT: value[i] = c->gait[k]; break;
        case R_POSE: value[i] = c->pose[k]; break;
        default: value[i] = c->step; break;
        }}
    }}
    return fmi2OK;
}}

"""


def _double(v: float | None, missing: float) -> str:
    v = missing if v is None else float(v)
    if math.isinf(v):
        return "INFINITY" if v > 0 else "-INFINITY"
    return repr(v)


def _c_string(text: str) -> str:
    return '"' + text.replace("\\", "\\\\").replace('"', '\\"') + '"'


def fmu_source(
    model: CompiledModel,
    variables: Sequence[Variable],
    guid: str,
    kinds: Sequence[str],
    start_p: Sequence[float],
    gait: Sequence[float],
    step: float,
) -> str:
    """The FMU's C for ``variables`` (value reference = position), with the parameter vector's start ``start_p``."""
    man = model.manifest
    name = man["sources"]["api"][0].removesuffix("_api.c")
    prefix = man["prefix"]
    derivs = [model.function(n) for n in ("fwd1_ode", "fwd1_marker", "fwd1_servo")]
    out_sources = [SOURCES[f"{src}.{key}" if src != "state" else "state"] for _, _, src, key, _, _ in OUTPUTS]
    out_rows = [model.state_index(key) if src == "state" else row for _, _, src, key, row, _ in OUTPUTS]
    amplitude = man["amplitude"]
    return (TEMPLATE + DERIVATIVES + MODES).format(
        model=man["model"],
        name=name,
        P=prefix,
        U=prefix.upper(),
        guid=guid,
        nx=len(model.state_names),
        np=len(model.param_names),
        nvr=len(variables),
        can_me=int("me" in kinds),
        can_cs=int("cs" in kinds),
        sz_arg=max(max(f.sz_arg() for f in derivs), 1),
        sz_res=max(max(f.sz_res() for f in derivs), 1),
        sz_iw=max(max(f.sz_iw() for f in derivs), 1),
        sz_w=max(max(f.sz_w() for f in derivs), 1),
        **{f"i_{n}": model.index(n) for n in GAIT_SET},
        roles=", ".join(str(ROLES.index(v.role)) for v in variables),
        indices=", ".join(str(v.index) for v in variables),
        minima=", ".join(_double(v.minimum, -math.inf) for v in variables),
        maxima=", ".join(_double(v.maximum, math.inf) for v in variables),
        names=", ".join(_c_string(v.name) for v in variables),
        out_sources=", ".join(map(str, out_sources)),
        out_rows=", ".join(map(str, out_rows)),
        start_p=", ".join(repr(float(v)) for v in start_p),
        start_gait=", ".join(repr(float(v)) for v in gait),
        start_step=repr(float(step)),
        a_ref=repr(float(amplitude["a_ref"])),
        gamma_ref=", ".join(repr(float(g)) for g in amplitude["gamma_ref"]),
    )
