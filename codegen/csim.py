"""The fixed-step simulation loop in C: one call runs one whole experiment.

CasADi's ``mapaccum`` fixes the number of steps when the code is generated and
repeats non-accumulated inputs per step; this loop takes any number of steps and
passes p and h once. It calls the generated ``rk4`` with work arrays on the
stack (their sizes are known when the code is generated), so it is re-entrant:
threads may simulate concurrently.
"""

from __future__ import annotations

import casadi as ca

HEADER = """\
#ifndef WEROFI_SIM_H
#define WEROFI_SIM_H
#ifdef __cplusplus
extern "C" {{
#endif

#define WEROFI_NX {nx}
#define WEROFI_NP {np}

/* Integrate n_steps RK4 steps of size h from x0 with parameters p.
 * traj receives WEROFI_NX * n_steps doubles: column k (traj + k * WEROFI_NX) is the
 * state after k + 1 steps. Returns 0, or the 1-based index of the first step whose
 * state is not finite (integration stops there). */
int werofi_simulate(const double *x0, const double *p, double h, long n_steps, double *traj);

#ifdef __cplusplus
}}
#endif
#endif
"""

SOURCE = """\
#include <math.h>
#include "werofi.h"
#include "werofi_sim.h"

int werofi_simulate(const double *x0, const double *p, double h, long n_steps, double *traj) {{
    const casadi_real *arg[{sz_arg}];
    casadi_real *res[{sz_res}];
    casadi_int iw[{sz_iw}];
    casadi_real w[{sz_w}];
    const double *x = x0;
    for (long k = 0; k < n_steps; ++k) {{
        double *next = traj + k * WEROFI_NX;
        arg[0] = x; arg[1] = p; arg[2] = &h;
        res[0] = next;
        if (rk4(arg, res, iw, w, 0)) return (int)(k + 1);
        for (int i = 0; i < WEROFI_NX; ++i) {{
            if (!isfinite(next[i])) return (int)(k + 1);
        }}
        x = next;
    }}
    return 0;
}}
"""


def sources(rk4: ca.Function, layout_comment: str) -> tuple[str, str]:
    """(werofi_sim.h, werofi_sim.c) for the generated ``rk4``."""
    nx, np_ = rk4.nnz_in(0), rk4.nnz_in(1)
    sizes = {
        "sz_arg": max(rk4.sz_arg(), 1),
        "sz_res": max(rk4.sz_res(), 1),
        "sz_iw": max(rk4.sz_iw(), 1),
        "sz_w": max(rk4.sz_w(), 1),
    }
    header = layout_comment + HEADER.format(nx=nx, np=np_)
    return header, layout_comment + SOURCE.format(**sizes)
