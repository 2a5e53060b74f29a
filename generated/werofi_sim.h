/* werofi_cg generated model (do not edit; run `make codegen`).
 * state x[14]: X, Y, Theta, Phi, dX, dY, dTheta, dPhi, xi1, xi2, chi1, chi2, dchi1, dchi2
 * parameters p[32]: c_m, c_f0, c_f12, c_f3, c_d0, c_d12, c_d3, K_s, c_n, c_r, c_my, c_s, d, u_cx, u_cy, nu1, nu2, delta12, delta21, mu12, mu21, gamma1, gamma2, alpha, b1, b2, k1, k2, marker_x, marker_y, EI_1, EI_2
 */
#ifndef WEROFI_SIM_H
#define WEROFI_SIM_H
#ifdef __cplusplus
extern "C" {
#endif

#define WEROFI_NX 14
#define WEROFI_NP 32

/* Integrate n_steps RK4 steps of size h from x0 with parameters p.
 * traj receives WEROFI_NX * n_steps doubles: column k (traj + k * WEROFI_NX) is the
 * state after k + 1 steps. Returns 0, or the 1-based index of the first step whose
 * state is not finite (integration stops there). */
int werofi_simulate(const double *x0, const double *p, double h, long n_steps, double *traj);

#ifdef __cplusplus
}
#endif
#endif
