"""The C API's source, ``<name>_api.c``: the template capi.py fills in from the manifest.

Formatted with ``str.format`` (doubled braces are C's). Each handle holds the state, the
parameter vector, the time and the work area of the generated functions it calls, sized
for the largest of them when the code is generated; nothing is global but constant tables.
"""

SOURCE = """\
/* {model}: the C API of {name}_api.h, generated from manifest.json (do not edit). */
#include <math.h>
#include <stdlib.h>
#include <string.h>
#include "{name}.h"
#include "{name}_api.h"

enum {{ NX = {nx}, NP = {np}, SZ_ARG = {sz_arg}, SZ_RES = {sz_res}, SZ_IW = {sz_iw}, SZ_W = {sz_w} }};
enum {{ I_THETA = {i_theta}, I_PHI = {i_phi}, I_X = {i_x}, I_Y = {i_y} }};
enum {{ I_NU1 = {i_nu1}, I_NU2 = {i_nu2}, I_GAMMA1 = {i_gamma1}, I_GAMMA2 = {i_gamma2}, I_B1 = {i_b1}, I_B2 = {i_b2} }};

typedef struct {{
    const char *name, *unit;
    double value, minimum;
}} param_row;

static const param_row PARAMS[NP] = {{
{param_rows}
}};
static const char *const STATE_NAMES[NX] = {{{state_names}}};
static const char *const STATE_UNITS[NX] = {{{state_units}}};
static const double A_REF = {a_ref}, GAMMA_REF[2] = {{{gamma_ref}}};

struct {P}model {{
    double x[NX], p[NP], t;
    /* The work area of the generated functions: one per handle, so handles share nothing. */
    const casadi_real *arg[SZ_ARG];
    casadi_real *res[SZ_RES];
    casadi_int iw[SZ_IW];
    casadi_real w[SZ_W];
}};

typedef int (*casadi_fn)(const casadi_real **, casadi_real **, casadi_int *, casadi_real *, int);

static int run({P}model *m, casadi_fn f) {{ return f(m->arg, m->res, m->iw, m->w, 0) ? {U}ERR_EVAL : {U}OK; }}

static int finite_all(const double *v, int n) {{
    for (int i = 0; i < n; ++i) {{
        if (!isfinite(v[i])) return 0;
    }}
    return 1;
}}

{P}model *{P}model_new(void) {{
    {P}model *m = calloc(1, sizeof(*m));
    if (!m) return NULL;
    for (int i = 0; i < NP; ++i) m->p[i] = PARAMS[i].value;
    if ({P}reset(m, 0.0, 0.0, 0.0) != {U}OK) {{
        free(m);
        return NULL;
    }}
    return m;
}}

void {P}free({P}model *m) {{ free(m); }}

int {P}param_index(const char *name) {{
    if (!name) return {U}ERR_NULL;
    for (int i = 0; i < NP; ++i) {{
        if (!strcmp(PARAMS[i].name, name)) return i;
    }}
    return {U}ERR_NAME;
}}

const char *{P}param_name(int index) {{ return index >= 0 && index < NP ? PARAMS[index].name : NULL; }}
const char *{P}param_unit(int index) {{ return index >= 0 && index < NP ? PARAMS[index].unit : NULL; }}
double {P}param_default(int index) {{ return index >= 0 && index < NP ? PARAMS[index].value : NAN; }}
double {P}param_min(int index) {{ return index >= 0 && index < NP ? PARAMS[index].minimum : NAN; }}
const char *{P}state_name(int index) {{ return index >= 0 && index < NX ? STATE_NAMES[index] : NULL; }}
const char *{P}state_unit(int index) {{ return index >= 0 && index < NX ? STATE_UNITS[index] : NULL; }}
const double *{P}params(const {P}model *m) {{ return m ? m->p : NULL; }}
double {P}time(const {P}model *m) {{ return m ? m->t : NAN; }}

int {P}set_param_at({P}model *m, int index, double value) {{
    if (!m) return {U}ERR_NULL;
    if (index < 0 || index >= NP) return {U}ERR_NAME;
    if (!isfinite(value) || value < PARAMS[index].minimum) return {U}ERR_RANGE;
    m->p[index] = value;
    return {U}OK;
}}

int {P}set_param({P}model *m, const char *name, double value) {{
    if (!m) return {U}ERR_NULL;
    const int i = {P}param_index(name);
    return i < 0 ? i : {P}set_param_at(m, i, value);
}}

int {P}get_param(const {P}model *m, const char *name, double *value) {{
    if (!m || !value) return {U}ERR_NULL;
    const int i = {P}param_index(name);
    if (i < 0) return i;
    *value = m->p[i];
    return {U}OK;
}}

int {P}set_gait({P}model *m, double frequency_hz, double amplitude_m, double bias_rad) {{
    if (!m) return {U}ERR_NULL;
    if (!(isfinite(frequency_hz) && frequency_hz > 0 && isfinite(amplitude_m) && amplitude_m > 0 && isfinite(bias_rad)))
        return {U}ERR_RANGE;
    m->p[I_NU1] = m->p[I_NU2] = frequency_hz;
    /* The runtime's order of operations (experiment_params), so that the values are equal to the last bit. */
    m->p[I_GAMMA1] = GAMMA_REF[0] * amplitude_m / A_REF;
    m->p[I_GAMMA2] = GAMMA_REF[1] * amplitude_m / A_REF;
    m->p[I_B1] = m->p[I_B2] = bias_rad;
    return {U}OK;
}}

int {P}reset({P}model *m, double heading_rad, double x_m, double y_m) {{
    if (!m) return {U}ERR_NULL;
    if (!(isfinite(heading_rad) && isfinite(x_m) && isfinite(y_m))) return {U}ERR_RANGE;
    double x0[NX] = {{0}}, beta[2];
    x0[I_THETA] = heading_rad;
    m->arg[0] = x0;
    m->arg[1] = m->p;
    m->res[0] = NULL; /* reel angles */
    m->res[1] = beta;
    m->res[2] = NULL; /* tail tip */
    const int status = run(m, {P}casadi_shape);
    if (status != {U}OK) return status;
    x0[I_PHI] = beta[1] / 2;
    x0[I_X] = x_m;
    x0[I_Y] = y_m;
    memcpy(m->x, x0, sizeof(x0));
    m->t = 0.0;
    return {U}OK;
}}

int {P}step({P}model *m, double h_s) {{
    if (!m) return {U}ERR_NULL;
    if (!(isfinite(h_s) && h_s > 0)) return {U}ERR_RANGE;
    double next[NX];
    m->arg[0] = m->x;
    m->arg[1] = m->p;
    m->arg[2] = &h_s;
    m->res[0] = next;
    const int status = run(m, {P}casadi_rk4);
    if (status != {U}OK) return status;
    if (!finite_all(next, NX)) return {U}ERR_DIVERGED;
    memcpy(m->x, next, sizeof(next));
    m->t += h_s;
    return {U}OK;
}}

int {P}marker({P}model *m, double pos[2], double vel[2]) {{
    if (!m) return {U}ERR_NULL;
    m->arg[0] = m->x;
    m->arg[1] = m->p;
    m->res[0] = pos;
    m->res[1] = vel;
    m->res[2] = NULL; /* speed */
    return run(m, {P}casadi_marker);
}}

int {P}servo({P}model *m, double tau[2], double power[2]) {{
    if (!m) return {U}ERR_NULL;
    m->arg[0] = m->x;
    m->arg[1] = m->p;
    m->res[0] = NULL; /* Q_beta */
    m->res[1] = tau;
    m->res[2] = power;
    for (int i = 3; i < 6; ++i) m->res[i] = NULL; /* A, dA, P_water */
    return run(m, {P}casadi_servo);
}}

int {P}get_state(const {P}model *m, double x[NX]) {{
    if (!m || !x) return {U}ERR_NULL;
    memcpy(x, m->x, sizeof(m->x));
    return {U}OK;
}}

int {P}set_state({P}model *m, const double x[NX]) {{
    if (!m || !x) return {U}ERR_NULL;
    if (!finite_all(x, NX)) return {U}ERR_RANGE;
    memcpy(m->x, x, sizeof(m->x));
    return {U}OK;
}}

int {P}derivatives({P}model *m, double xdot[NX]) {{
    if (!m || !xdot) return {U}ERR_NULL;
    m->arg[0] = m->x;
    m->arg[1] = m->p;
    m->res[0] = xdot;
    return run(m, {P}casadi_ode);
}}

const char *{P}strerror(int code) {{
    switch (code) {{
    case {U}OK: return "no error";
    case {U}ERR_NULL: return "a NULL handle or output pointer";
    case {U}ERR_NAME: return "no parameter of that name or index";
    case {U}ERR_RANGE: return "a value that is not finite or outside its documented bounds";
    case {U}ERR_DIVERGED: return "the step's state is not finite (the step is too large for the dynamics)";
    case {U}ERR_EVAL: return "a generated function failed";
    default: return "unknown error code";
    }}
}}
"""
