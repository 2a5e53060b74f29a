/* werofi_cg generated model (do not edit; run `make codegen`).
 * state x[14]: X, Y, Theta, Phi, dX, dY, dTheta, dPhi, xi1, xi2, chi1, chi2, dchi1, dchi2
 * parameters p[33]: c_m, c_f0, c_f12, c_f3, c_d0, c_d12, c_d3, K_s, c_n, c_r, c_my, c_s, d, u_cx, u_cy, nu1, nu2, delta12, delta21, mu12, mu21, gamma1, gamma2, alpha, b1, b2, k1, k2, marker_x, marker_y, EI_1, EI_2, tau_s
 */
/* WE-Rofi: the C API of werofi_api.h, generated from manifest.json (do not edit). */
#include <math.h>
#include <stdlib.h>
#include <string.h>
#include "werofi.h"
#include "werofi_api.h"

enum { NX = 14, NP = 33, SZ_ARG = 5, SZ_RES = 6, SZ_IW = 1, SZ_W = 191 };
enum { I_THETA = 2, I_PHI = 3, I_X = 0, I_Y = 1 };
enum { I_NU1 = 15, I_NU2 = 16, I_GAMMA1 = 21, I_GAMMA2 = 22, I_B1 = 24, I_B2 = 25 };

typedef struct {
    const char *name, *unit;
    double value, minimum;
} param_row;

static const param_row PARAMS[NP] = {
    {"c_m", "-", 0.01, 0.0},
    {"c_f0", "-", 0.0123, 0.0},
    {"c_f12", "-", 0.5949, 0.0},
    {"c_f3", "-", 1.0, 0.0},
    {"c_d0", "-", 2.1413, 0.0},
    {"c_d12", "-", 10.0, 0.0},
    {"c_d3", "-", 0.7232, 0.0},
    {"K_s", "N m/rad", 1.5867, 0.0},
    {"c_n", "-", 0.0, 0.0},
    {"c_r", "N m s^2", 0.0, 0.0},
    {"c_my", "-", 0.0, 0.0},
    {"c_s", "N m s/rad", 0.0, 0.0},
    {"d", "s", 0.0, 0.0},
    {"u_cx", "m/s", 0.0, -INFINITY},
    {"u_cy", "m/s", 0.0, -INFINITY},
    {"nu1", "Hz", 2.0, 0.0},
    {"nu2", "Hz", 2.0, 0.0},
    {"delta12", "-", -0.41, -INFINITY},
    {"delta21", "-", 0.64, -INFINITY},
    {"mu12", "rad", 1.76, -INFINITY},
    {"mu21", "rad", 1.06, -INFINITY},
    {"gamma1", "rad", 0.66, 0.0},
    {"gamma2", "rad", 0.57, 0.0},
    {"alpha", "-", 20.0, 0.0},
    {"b1", "rad", 0.0, -INFINITY},
    {"b2", "rad", 0.0, -INFINITY},
    {"k1", "-", 0.67, 0.0},
    {"k2", "-", 0.67, 0.0},
    {"marker_x", "m", 0.1315, -INFINITY},
    {"marker_y", "m", 0.0, -INFINITY},
    {"EI_1", "N m^2", 0.05, 0.0},
    {"EI_2", "N m^2", 0.05, 0.0},
    {"tau_s", "s", 0.0, 0.0}
};
static const char *const STATE_NAMES[NX] = {"X", "Y", "Theta", "Phi", "dX", "dY", "dTheta", "dPhi", "xi1", "xi2", "chi1", "chi2", "dchi1", "dchi2"};
static const char *const STATE_UNITS[NX] = {"m", "m", "rad", "rad", "m/s", "m/s", "rad/s", "rad/s", "rad", "rad", "rad", "rad", "rad/s", "rad/s"};
static const double A_REF = 0.085, GAMMA_REF[2] = {0.66, 0.57};

struct werofi_model {
    double x[NX], p[NP], t;
    /* The work area of the generated functions: one per handle, so handles share nothing. */
    const casadi_real *arg[SZ_ARG];
    casadi_real *res[SZ_RES];
    casadi_int iw[SZ_IW];
    casadi_real w[SZ_W];
};

typedef int (*casadi_fn)(const casadi_real **, casadi_real **, casadi_int *, casadi_real *, int);

static int run(werofi_model *m, casadi_fn f) { return f(m->arg, m->res, m->iw, m->w, 0) ? WEROFI_ERR_EVAL : WEROFI_OK; }

static int finite_all(const double *v, int n) {
    for (int i = 0; i < n; ++i) {
        if (!isfinite(v[i])) return 0;
    }
    return 1;
}

werofi_model *werofi_model_new(void) {
    werofi_model *m = calloc(1, sizeof(*m));
    if (!m) return NULL;
    for (int i = 0; i < NP; ++i) m->p[i] = PARAMS[i].value;
    if (werofi_reset(m, 0.0, 0.0, 0.0) != WEROFI_OK) {
        free(m);
        return NULL;
    }
    return m;
}

void werofi_free(werofi_model *m) { free(m); }

int werofi_param_index(const char *name) {
    if (!name) return WEROFI_ERR_NULL;
    for (int i = 0; i < NP; ++i) {
        if (!strcmp(PARAMS[i].name, name)) return i;
    }
    return WEROFI_ERR_NAME;
}

const char *werofi_param_name(int index) { return index >= 0 && index < NP ? PARAMS[index].name : NULL; }
const char *werofi_param_unit(int index) { return index >= 0 && index < NP ? PARAMS[index].unit : NULL; }
double werofi_param_default(int index) { return index >= 0 && index < NP ? PARAMS[index].value : NAN; }
double werofi_param_min(int index) { return index >= 0 && index < NP ? PARAMS[index].minimum : NAN; }
const char *werofi_state_name(int index) { return index >= 0 && index < NX ? STATE_NAMES[index] : NULL; }
const char *werofi_state_unit(int index) { return index >= 0 && index < NX ? STATE_UNITS[index] : NULL; }
const double *werofi_params(const werofi_model *m) { return m ? m->p : NULL; }
double werofi_time(const werofi_model *m) { return m ? m->t : NAN; }

int werofi_set_param_at(werofi_model *m, int index, double value) {
    if (!m) return WEROFI_ERR_NULL;
    if (index < 0 || index >= NP) return WEROFI_ERR_NAME;
    if (!isfinite(value) || value < PARAMS[index].minimum) return WEROFI_ERR_RANGE;
    m->p[index] = value;
    return WEROFI_OK;
}

int werofi_set_param(werofi_model *m, const char *name, double value) {
    if (!m) return WEROFI_ERR_NULL;
    const int i = werofi_param_index(name);
    return i < 0 ? i : werofi_set_param_at(m, i, value);
}

int werofi_get_param(const werofi_model *m, const char *name, double *value) {
    if (!m || !value) return WEROFI_ERR_NULL;
    const int i = werofi_param_index(name);
    if (i < 0) return i;
    *value = m->p[i];
    return WEROFI_OK;
}

int werofi_set_gait(werofi_model *m, double frequency_hz, double amplitude_m, double bias_rad) {
    if (!m) return WEROFI_ERR_NULL;
    if (!(isfinite(frequency_hz) && frequency_hz > 0 && isfinite(amplitude_m) && amplitude_m > 0 && isfinite(bias_rad)))
        return WEROFI_ERR_RANGE;
    m->p[I_NU1] = m->p[I_NU2] = frequency_hz;
    /* The runtime's order of operations (experiment_params), so that the values are equal to the last bit. */
    m->p[I_GAMMA1] = GAMMA_REF[0] * amplitude_m / A_REF;
    m->p[I_GAMMA2] = GAMMA_REF[1] * amplitude_m / A_REF;
    m->p[I_B1] = m->p[I_B2] = bias_rad;
    return WEROFI_OK;
}

int werofi_reset(werofi_model *m, double heading_rad, double x_m, double y_m) {
    if (!m) return WEROFI_ERR_NULL;
    if (!(isfinite(heading_rad) && isfinite(x_m) && isfinite(y_m))) return WEROFI_ERR_RANGE;
    double x0[NX] = {0}, beta[2];
    x0[I_THETA] = heading_rad;
    m->arg[0] = x0;
    m->arg[1] = m->p;
    m->res[0] = NULL; /* reel angles */
    m->res[1] = beta;
    m->res[2] = NULL; /* tail tip */
    const int status = run(m, werofi_casadi_shape);
    if (status != WEROFI_OK) return status;
    x0[I_PHI] = beta[1] / 2;
    x0[I_X] = x_m;
    x0[I_Y] = y_m;
    memcpy(m->x, x0, sizeof(x0));
    m->t = 0.0;
    return WEROFI_OK;
}

int werofi_step(werofi_model *m, double h_s) {
    if (!m) return WEROFI_ERR_NULL;
    if (!(isfinite(h_s) && h_s > 0)) return WEROFI_ERR_RANGE;
    double next[NX];
    m->arg[0] = m->x;
    m->arg[1] = m->p;
    m->arg[2] = &h_s;
    m->res[0] = next;
    const int status = run(m, werofi_casadi_rk4);
    if (status != WEROFI_OK) return status;
    if (!finite_all(next, NX)) return WEROFI_ERR_DIVERGED;
    memcpy(m->x, next, sizeof(next));
    m->t += h_s;
    return WEROFI_OK;
}

int werofi_marker(werofi_model *m, double pos[2], double vel[2]) {
    if (!m) return WEROFI_ERR_NULL;
    m->arg[0] = m->x;
    m->arg[1] = m->p;
    m->res[0] = pos;
    m->res[1] = vel;
    m->res[2] = NULL; /* speed */
    return run(m, werofi_casadi_marker);
}

int werofi_servo(werofi_model *m, double tau[2], double power[2]) {
    if (!m) return WEROFI_ERR_NULL;
    m->arg[0] = m->x;
    m->arg[1] = m->p;
    m->res[0] = NULL; /* Q_beta */
    m->res[1] = tau;
    m->res[2] = power;
    for (int i = 3; i < 6; ++i) m->res[i] = NULL; /* A, dA, P_water */
    return run(m, werofi_casadi_servo);
}

int werofi_get_state(const werofi_model *m, double x[NX]) {
    if (!m || !x) return WEROFI_ERR_NULL;
    memcpy(x, m->x, sizeof(m->x));
    return WEROFI_OK;
}

int werofi_set_state(werofi_model *m, const double x[NX]) {
    if (!m || !x) return WEROFI_ERR_NULL;
    if (!finite_all(x, NX)) return WEROFI_ERR_RANGE;
    memcpy(m->x, x, sizeof(m->x));
    return WEROFI_OK;
}

int werofi_derivatives(werofi_model *m, double xdot[NX]) {
    if (!m || !xdot) return WEROFI_ERR_NULL;
    m->arg[0] = m->x;
    m->arg[1] = m->p;
    m->res[0] = xdot;
    return run(m, werofi_casadi_ode);
}

const char *werofi_strerror(int code) {
    switch (code) {
    case WEROFI_OK: return "no error";
    case WEROFI_ERR_NULL: return "a NULL handle or output pointer";
    case WEROFI_ERR_NAME: return "no parameter of that name or index";
    case WEROFI_ERR_RANGE: return "a value that is not finite or outside its documented bounds";
    case WEROFI_ERR_DIVERGED: return "the step's state is not finite (the step is too large for the dynamics)";
    case WEROFI_ERR_EVAL: return "a generated function failed";
    default: return "unknown error code";
    }
}
