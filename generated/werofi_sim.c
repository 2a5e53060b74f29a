/* werofi_cg generated model (do not edit; run `make codegen`).
 * state x[14]: X, Y, Theta, Phi, dX, dY, dTheta, dPhi, xi1, xi2, chi1, chi2, dchi1, dchi2
 * parameters p[32]: c_m, c_f0, c_f12, c_f3, c_d0, c_d12, c_d3, K_s, c_n, c_r, c_my, c_s, d, u_cx, u_cy, nu1, nu2, delta12, delta21, mu12, mu21, gamma1, gamma2, alpha, b1, b2, k1, k2, marker_x, marker_y, EI_1, EI_2
 */
#include <math.h>
#include "werofi.h"
#include "werofi_sim.h"

int werofi_simulate(const double *x0, const double *p, double h, long n_steps, double *traj) {
    const casadi_real *arg[5];
    casadi_real *res[2];
    casadi_int iw[1];
    casadi_real w[186];
    const double *x = x0;
    for (long k = 0; k < n_steps; ++k) {
        double *next = traj + k * WEROFI_NX;
        arg[0] = x; arg[1] = p; arg[2] = &h;
        res[0] = next;
        if (rk4(arg, res, iw, w, 0)) return (int)(k + 1);
        for (int i = 0; i < WEROFI_NX; ++i) {
            if (!isfinite(next[i])) return (int)(k + 1);
        }
        x = next;
    }
    return 0;
}
