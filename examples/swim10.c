/* Embed the generated WE-Rofi model in a C program: gcc and libm, nothing else.
 *
 *   gcc -O2 -I../generated swim10.c ../generated/werofi.c ../generated/werofi_sim.c -lm -o swim10
 *   ./swim10
 *
 * Runs a 10 s swim (3000 RK4 steps of 1/300 s) from rest at
 * the origin, with the paper's Table III parameters at 2 Hz and 8.5 cm (one call of
 * werofi_simulate), and prints the final state and the marker's mean speed over the last second.
 * The parameter order is the one in the header comment of werofi.h.
 */
#include <stdio.h>
#include <stdlib.h>
#include "werofi.h"
#include "werofi_sim.h"

#define NX 14
#define NP 30
#define STEPS 3000

static void *xmalloc(size_t n) {
    void *p = malloc(n ? n : 1);
    if (!p) { fprintf(stderr, "out of memory\n"); exit(1); }
    return p;
}

/* Call a generated function with the work arrays it asks for. */
typedef int (*fun_t)(const casadi_real **, casadi_real **, casadi_int *, casadi_real *, int);
typedef int (*work_t)(casadi_int *, casadi_int *, casadi_int *, casadi_int *);

static void call(fun_t f, work_t work, const casadi_real **arg, int n_in, casadi_real **res, int n_out) {
    casadi_int n_arg, n_res, n_iw, n_w;
    work(&n_arg, &n_res, &n_iw, &n_w);
    const casadi_real **a = xmalloc(sizeof(*a) * n_arg);
    casadi_real **r = xmalloc(sizeof(*r) * n_res);
    casadi_int *iw = xmalloc(sizeof(*iw) * n_iw);
    casadi_real *w = xmalloc(sizeof(*w) * n_w);
    for (casadi_int i = 0; i < n_arg; ++i) a[i] = i < n_in ? arg[i] : 0;
    for (casadi_int i = 0; i < n_res; ++i) r[i] = i < n_out ? res[i] : 0;
    if (f(a, r, iw, w, 0)) { fprintf(stderr, "evaluation failed\n"); exit(1); }
    free(a); free(r); free(iw); free(w);
}

int main(void) {
    /* c_m c_f0 c_f12 c_f3 c_d0 c_d12 c_d3 K_s | c_n c_r c_my c_s d u_cx u_cy |
       nu1 nu2 delta12 delta21 mu12 mu21 gamma1 gamma2 alpha b1 b2 | k1 k2 | marker_x marker_y */
    const casadi_real p[NP] = {0.0100, 0.0123, 0.5949, 1.0000, 2.1413, 10.00, 0.7232, 1.5867,
                               0, 0, 0, 0, 0, 0, 0,
                               2.0, 2.0, -0.41, 0.64, 1.76, 1.06, 0.66, 0.57, 20.0, 0.0, 0.0,
                               0.67, 0.67, 0.1315, 0.0};
    casadi_real x0[NX] = {0};  /* at rest, CPG at zero, Phi = beta2(0)/2 = 0 without bias */
    casadi_real h = 1.0 / 300.0;
    casadi_real *traj = xmalloc(sizeof(casadi_real) * NX * STEPS);

    if (werofi_simulate(x0, p, h, STEPS, traj)) { fprintf(stderr, "integration failed\n"); return 1; }

    /* Mean marker speed over the last second (300 steps). */
    double sum = 0;
    for (int k = STEPS - 300; k < STEPS; ++k) {
        casadi_real pos[2], vel[2], speed;
        const casadi_real *ma[2] = {traj + NX * k, p};
        casadi_real *mr[3] = {pos, vel, &speed};
        call(marker, marker_work, ma, 2, mr, 3);
        sum += speed;
    }
    printf("final_state");
    for (int i = 0; i < NX; ++i) printf(" %.17g", traj[NX * (STEPS - 1) + i]);
    printf("\nmean_speed_last_second %.17g\n", sum / 300);
    free(traj);
    return 0;
}
