/* werofi_cg generated model (do not edit; run `make codegen`).
 * state x[14]: X, Y, Theta, Phi, dX, dY, dTheta, dPhi, xi1, xi2, chi1, chi2, dchi1, dchi2
 * parameters p[33]: c_m, c_f0, c_f12, c_f3, c_d0, c_d12, c_d3, K_s, c_n, c_r, c_my, c_s, d, u_cx, u_cy, nu1, nu2, delta12, delta21, mu12, mu21, gamma1, gamma2, alpha, b1, b2, k1, k2, marker_x, marker_y, EI_1, EI_2, tau_s
 */
#ifndef WEROFI_API_H
#define WEROFI_API_H
/* WE-Rofi: a C API for controller loops, generated from manifest.json (do not edit).
 *
 * Build: compile werofi.c (CasADi's C; any flags, e.g. -O2) and werofi_api.c, link with -lm.
 * Units: SI throughout (m, s, rad, N m, W); angles in radians, positive counter-clockwise.
 * Frames: x, y are world coordinates; the fish swims toward -X_0 of its head frame, so at
 *   heading Theta it travels along (-cos Theta, -sin Theta).
 * Errors: every int function returns WEROFI_OK (0) or a negative WEROFI_ERR_* code and then
 *   leaves the model as it was; nothing here exits, prints or allocates after model_new.
 * Threads: no global state. Each handle owns its parameters, state and work area, so
 *   threads may step their own handles at the same time; one handle is not to be used by
 *   two threads at once.
 */
#ifdef __cplusplus
extern "C" {
#endif

#define WEROFI_N_STATES 14
#define WEROFI_N_PARAMS 33

enum {
    WEROFI_OK = 0,
    WEROFI_ERR_NULL = -1,     /* a NULL handle or output pointer */
    WEROFI_ERR_NAME = -2,     /* no parameter of that name (or index) */
    WEROFI_ERR_RANGE = -3,    /* a value not finite, or outside the bounds documented below */
    WEROFI_ERR_DIVERGED = -4, /* the step's state is not finite: the step is too large for the dynamics */
    WEROFI_ERR_EVAL = -5      /* a generated function reported a failure */
};

typedef struct werofi_model werofi_model;

/* Parameters, in the order of the parameter vector: index, name [unit], default; lower bound.
 * There are no upper bounds in the model itself; outside the operating ranges of
 * docs/model.md the model is extrapolated.
 *   0 c_m [-] 0.01; >= 0: added-mass coefficient, all links
 *   1 c_f0 [-] 0.0123; >= 0: axial friction coefficient, head
 *   2 c_f12 [-] 0.5949; >= 0: axial friction coefficient, tail links L1, L2
 *   3 c_f3 [-] 1.0; >= 0: axial friction coefficient, caudal fin
 *   4 c_d0 [-] 2.1413; >= 0: lateral drag coefficient, head
 *   5 c_d12 [-] 10.0; >= 0: lateral drag coefficient, tail links L1, L2
 *   6 c_d3 [-] 0.7232; >= 0: lateral drag coefficient, caudal fin
 *   7 K_s [N m/rad] 1.5867; >= 0: PF-joint torsion spring
 *   8 c_n [-] 0.0; >= 0: caudal-fin normal-force coefficient
 *   9 c_r [N m s^2] 0.0; >= 0: head yaw quadratic damping
 *  10 c_my [-] 0.0; >= 0: lateral added-mass coefficient
 *  11 c_s [N m s/rad] 0.0; >= 0: PF-joint viscous damping
 *  12 d [s] 0.0; >= 0: servo delay
 *  13 u_cx [m/s] 0.0; any finite value: current along X_w
 *  14 u_cy [m/s] 0.0; any finite value: current along Y_w
 *  15 nu1 [Hz] 2.0; >= 0: oscillator 1 frequency
 *  16 nu2 [Hz] 2.0; >= 0: oscillator 2 frequency
 *  17 delta12 [-] -0.41; any finite value: coupling weight 1<-2
 *  18 delta21 [-] 0.64; any finite value: coupling weight 2<-1
 *  19 mu12 [rad] 1.76; any finite value: coupling phase 1<-2
 *  20 mu21 [rad] 1.06; any finite value: coupling phase 2<-1
 *  21 gamma1 [rad] 0.66; >= 0: oscillator 1 target amplitude (0.66 at a = 8.5 cm)
 *  22 gamma2 [rad] 0.57; >= 0: oscillator 2 target amplitude (0.57 at a = 8.5 cm)
 *  23 alpha [-] 20.0; >= 0: amplitude convergence rate, both oscillators
 *  24 b1 [rad] 0.0; any finite value: oscillator 1 offset (turning bias)
 *  25 b2 [rad] 0.0; any finite value: oscillator 2 offset (turning bias)
 *  26 k1 [-] 0.67; >= 0: wire ratio R_D1 / r_1
 *  27 k2 [-] 0.67; >= 0: wire ratio R_D2 / r_2
 *  28 marker_x [m] 0.1315; any finite value: tracked point in the head frame C0, along X_0
 *  29 marker_y [m] 0.0; any finite value: tracked point in the head frame C0, along Y_0
 *  30 EI_1 [N m^2] 0.05; >= 0: bending stiffness of spine arc 1 (assumed: the paper gives none)
 *  31 EI_2 [N m^2] 0.05; >= 0: bending stiffness of spine arc 2 (assumed: the paper gives none)
 *  32 tau_s [s] 0.0; >= 0: servo time constant (first-order lag of each reel)
 */

/* States, in the order of the state vector: index, name [unit].
 *   0 X [m]
 *   1 Y [m]
 *   2 Theta [rad]
 *   3 Phi [rad]
 *   4 dX [m/s]
 *   5 dY [m/s]
 *   6 dTheta [rad/s]
 *   7 dPhi [rad/s]
 *   8 xi1 [rad]
 *   9 xi2 [rad]
 *  10 chi1 [rad]
 *  11 chi2 [rad]
 *  12 dchi1 [rad/s]
 *  13 dchi2 [rad/s]
 */

/* A new model at the default parameters, reset(0, 0, 0); NULL when out of memory. */
werofi_model *werofi_model_new(void);
/* Frees the model (NULL is accepted). */
void werofi_free(werofi_model *m);

/* Set or read one parameter by its name above; WEROFI_ERR_NAME, WEROFI_ERR_RANGE. */
int werofi_set_param(werofi_model *m, const char *name, double value);
int werofi_get_param(const werofi_model *m, const char *name, double *value);

/* The gait: swing frequency f > 0 [Hz], commanded tail-tip amplitude a > 0 [m] (head frame),
 * CPG bias b [rad] (b > 0 turns the fish clockwise: Theta decreases). Sets nu1 = nu2 = f,
 * gamma_i = gamma_ref_i a / a_ref (gamma_ref = (0.66, 0.57), a_ref = 0.085 m) and b1 = b2 = b.
 * It changes parameters only: the CPG's state goes on, so a controller may change the gait
 * between steps. */
int werofi_set_gait(werofi_model *m, double frequency_hz, double amplitude_m, double bias_rad);

/* At rest at time 0: heading Theta [rad], the nose O_0 (head frame origin) at (x, y) [m],
 * every rate zero, the CPG at zero, Phi at its rest angle beta_2(0)/2. */
int werofi_reset(werofi_model *m, double heading_rad, double x_m, double y_m);

/* One classical Runge-Kutta step of h > 0 seconds of the whole state (the CPG included).
 * The fish needs small steps: 1/300 s holds the marker within 0.1 mm over 10 s at 2 Hz. */
int werofi_step(werofi_model *m, double h_s);

/* The marker (tracked point, parameters marker_x, marker_y in the head frame): world
 * position [m] and velocity [m/s]. Either pointer may be NULL. */
int werofi_marker(werofi_model *m, double pos[2], double vel[2]);

/* The servos at the current state: reel torques tau1, tau2 [N m] and mechanical powers
 * P1, P2 [W] (positive: the servo does work on the wires). Either pointer may be NULL. */
int werofi_servo(werofi_model *m, double tau[2], double power[2]);

/* Lower level, for simulators: the time since reset [s], the state vector, dx/dt. */
double werofi_time(const werofi_model *m);
int werofi_get_state(const werofi_model *m, double x[WEROFI_N_STATES]);
int werofi_set_state(werofi_model *m, const double x[WEROFI_N_STATES]);
int werofi_derivatives(werofi_model *m, double xdot[WEROFI_N_STATES]);

/* The parameter table by index (0 .. WEROFI_N_PARAMS - 1): its index for a name
 * (WEROFI_ERR_NAME if none), name, unit, default and lower bound; NULL or NaN out of range. */
int werofi_param_index(const char *name);
const char *werofi_param_name(int index);
const char *werofi_param_unit(int index);
double werofi_param_default(int index);
double werofi_param_min(int index);
int werofi_set_param_at(werofi_model *m, int index, double value);
/* The whole parameter vector (WEROFI_N_PARAMS doubles, in the order above), read only. */
const double *werofi_params(const werofi_model *m);
const char *werofi_state_name(int index);
const char *werofi_state_unit(int index);

/* A sentence for an error code. */
const char *werofi_strerror(int code);

#ifdef __cplusplus
}
#endif
#endif
