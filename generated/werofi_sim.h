/* werofi_cg generated model (do not edit; run `make codegen`).
 * state x[14]: X, Y, Theta, Phi, dX, dY, dTheta, dPhi, xi1, xi2, chi1, chi2, dchi1, dchi2
 * parameters p[33]: c_m, c_f0, c_f12, c_f3, c_d0, c_d12, c_d3, K_s, c_n, c_r, c_my, c_s, d, u_cx, u_cy, nu1, nu2, delta12, delta21, mu12, mu21, gamma1, gamma2, alpha, b1, b2, k1, k2, marker_x, marker_y, EI_1, EI_2, tau_s
 */
#ifndef WEROFI_SIM_H
#define WEROFI_SIM_H
#ifdef __cplusplus
extern "C" {
#endif

#define WEROFI_NX 14
#define WEROFI_NP 33
/* Sensitivities: directions per pass, the states that carry them (x[0 .. WEROFI_SENS_NX-1]:
 * q and dq; the CPG's do not depend on the parameters below) and the parameters a
 * direction may move: p[0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 26, 27, 28, 29, 32] (c_m, c_f0, c_f12, c_f3, c_d0, c_d12, c_d3, K_s, c_n, c_r, c_my, c_s, d, u_cx, u_cy, k1, k2, marker_x, marker_y, tau_s). */
#define WEROFI_SENS_K 8
#define WEROFI_SENS_NX 8
#define WEROFI_SENS_NP 20

/* Integrate n_steps RK4 steps of size h from x0 with parameters p.
 * traj receives WEROFI_NX * n_steps doubles: column k (traj + k * WEROFI_NX) is the
 * state after k + 1 steps. Returns 0, or the 1-based index of the first step whose
 * state is not finite (integration stops there). */
int werofi_simulate(const double *x0, const double *p, double h, long n_steps, double *traj);

/* werofi_simulate and the sensitivities S = dx[0 .. WEROFI_SENS_NX-1]/dtheta to
 * WEROFI_SENS_K directions theta, given dp/dtheta. Arrays are row-major with the
 * direction last: S0 and each step's block of straj are WEROFI_SENS_NX x WEROFI_SENS_K
 * (entry i, direction j at i * WEROFI_SENS_K + j), P is WEROFI_SENS_NP x WEROFI_SENS_K
 * (row r: the sensitivity parameter listed r-th above). straj + k * WEROFI_SENS_NX *
 * WEROFI_SENS_K holds S after k + 1 steps. Same return value as werofi_simulate (a step
 * whose state or sensitivity is not finite). */
int werofi_simulate_sens(const double *x0, const double *S0, const double *p, const double *P, double h,
                         long n_steps, double *traj, double *straj);

/* The marker (marker(x, p): pos, vel, speed) and its sensitivities at n states xs (n x
 * WEROFI_NX) with sensitivities Ss (n blocks of WEROFI_SENS_NX x WEROFI_SENS_K), as above:
 * pos, vel (n x 2), speed (n), dpos, dvel (n x 2 x WEROFI_SENS_K), dspeed (n x WEROFI_SENS_K). */
void werofi_marker_sens(long n, const double *xs, const double *Ss, const double *p, const double *P, double *pos,
                        double *dpos, double *vel, double *dvel, double *speed, double *dspeed);

/* Each link's frame in the world (frames(x, p)) and its sensitivities at n states xs (n x
 * WEROFI_NX) with sensitivities Ss (n blocks of WEROFI_SENS_NX x WEROFI_SENS_K, as above):
 * origin, axis (n x 8: joint J_i at [2i, 2i+1], link axis e_i = (cos, sin) theta_i likewise),
 * dorigin, daxis (n x 8 x WEROFI_SENS_K). A point at (a_x, a_y) in link i's frame is
 * origin_i + a_x e_i + a_y (-e_iy, e_ix). */
void werofi_frames_sens(long n, const double *xs, const double *Ss, const double *p, const double *P, double *origin,
                        double *dorigin, double *axis, double *daxis);

#ifdef __cplusplus
}
#endif
#endif
