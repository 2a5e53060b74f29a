"""The simulation loops in C: one call runs one whole experiment, with or without sensitivities.

CasADi's ``mapaccum`` fixes the number of steps when the code is generated and
repeats non-accumulated inputs per step; these loops take any number of steps and
pass p and h once. Every name carries the model's prefix (``werofi_`` for the library
fish; macros in upper case, ``WEROFI_NX``); the names below are the library fish's.
``werofi_simulate`` calls the generated ``werofi_casadi_rk4`` with work arrays
on the stack (their sizes are known when the code is generated), so it is
re-entrant: threads may simulate concurrently.

``werofi_simulate_sens`` integrates the state and its sensitivities to K parameter
directions in one pass (sensitivity.py): each RK4 stage calls the stage tangent once
for all K directions. Its state trajectory is the same arithmetic as ``rk4`` and
equals ``werofi_simulate``'s to the last bit. ``werofi_marker_sens`` evaluates the
marker and its sensitivities at given states (the sampled ones). On x86-64 with GCC or
Clang the stage tangent is also compiled for AVX2 and AVX-512 and the CPU picks at run
time (``WEROFI_SENS_ISA=base`` or ``avx2`` caps it); elsewhere the plain-C version runs.
All variants do the same operations in the same order: their results are equal to the
last bit. The stage functions' own names (``werofi_sens_ode_<variant>``, the vector types
``werofi_v4``, ``werofi_v8``) are those sensitivity.py writes: static, so local to the file
whatever the prefix.
"""

from __future__ import annotations

import casadi as ca

from codegen.sensitivity import Sensitivity

HEADER = """\
#ifndef {U}SIM_H
#define {U}SIM_H
#ifdef __cplusplus
extern "C" {{
#endif

#define {U}NX {nx}
#define {U}NP {np}
/* Sensitivities: directions per pass, the states that carry them (x[0 .. {U}SENS_NX-1]:
 * q and dq; the CPG's do not depend on the parameters below) and the parameters a
 * direction may move: p[{sens_idx}] ({sens_names}). */
#define {U}SENS_K {lanes}
#define {U}SENS_NX {n_mech}
#define {U}SENS_NP {n_sens}

/* Integrate n_steps RK4 steps of size h from x0 with parameters p.
 * traj receives {U}NX * n_steps doubles: column k (traj + k * {U}NX) is the
 * state after k + 1 steps. Returns 0, or the 1-based index of the first step whose
 * state is not finite (integration stops there). */
int {P}simulate(const double *x0, const double *p, double h, long n_steps, double *traj);

/* {P}simulate and the sensitivities S = dx[0 .. {U}SENS_NX-1]/dtheta to
 * {U}SENS_K directions theta, given dp/dtheta. Arrays are row-major with the
 * direction last: S0 and each step's block of straj are {U}SENS_NX x {U}SENS_K
 * (entry i, direction j at i * {U}SENS_K + j), P is {U}SENS_NP x {U}SENS_K
 * (row r: the sensitivity parameter listed r-th above). straj + k * {U}SENS_NX *
 * {U}SENS_K holds S after k + 1 steps. Same return value as {P}simulate (a step
 * whose state or sensitivity is not finite). */
int {P}simulate_sens(const double *x0, const double *S0, const double *p, const double *P, double h,
                         long n_steps, double *traj, double *straj);

/* The marker (marker(x, p): pos, vel, speed) and its sensitivities at n states xs (n x
 * {U}NX) with sensitivities Ss (n blocks of {U}SENS_NX x {U}SENS_K), as above:
 * pos, vel (n x 2), speed (n), dpos, dvel (n x 2 x {U}SENS_K), dspeed (n x {U}SENS_K). */
void {P}marker_sens(long n, const double *xs, const double *Ss, const double *p, const double *P, double *pos,
                        double *dpos, double *vel, double *dvel, double *speed, double *dspeed);
{extra}
#ifdef __cplusplus
}}
#endif
#endif
"""

SOURCE = """\
#include <math.h>
#include <stdlib.h>
#include <string.h>
#include "{name}.h"
#include "{name}_sim.h"

int {P}simulate(const double *x0, const double *p, double h, long n_steps, double *traj) {{
    const casadi_real *arg[{sz_arg}];
    casadi_real *res[{sz_res}];
    casadi_int iw[{sz_iw}];
    casadi_real w[{sz_w}];
    const double *x = x0;
    for (long k = 0; k < n_steps; ++k) {{
        double *next = traj + k * {U}NX;
        arg[0] = x; arg[1] = p; arg[2] = &h;
        res[0] = next;
        if ({P}casadi_rk4(arg, res, iw, w, 0)) return (int)(k + 1);
        for (int i = 0; i < {U}NX; ++i) {{
            if (!isfinite(next[i])) return (int)(k + 1);
        }}
        x = next;
    }}
    return 0;
}}
"""

#: One RK4 loop per stage variant; the arithmetic of x is rk4's (emit.py) operation for operation.
LOOP = """\
{attribute}static int {P}sim_sens_{variant}(const double *x0, const double *S0, const double *p, const double *P,
                                double h, long n_steps, double *traj, double *straj) {{
    enum {{ NS = {U}SENS_NX * {U}SENS_K }};
    double k[4][{U}NX], dk[4][NS], xs[{U}NX], ss[NS];
    const double *x = x0, *S = S0;
    const double h2 = h / 2, h6 = h / 6;
    for (long n = 0; n < n_steps; ++n) {{
        double *xn = traj + n * {U}NX, *sn = straj + n * NS;
        werofi_sens_ode_{variant}(x, p, S, P, k[0], dk[0]);
        for (int st = 1; st < 4; ++st) {{
            const double a = st < 3 ? h2 : h;
            for (int i = 0; i < {U}NX; ++i) {{
                const double step = a * k[st - 1][i];
                xs[i] = x[i] + step;
            }}
            for (int i = 0; i < NS; ++i) ss[i] = S[i] + a * dk[st - 1][i];
            werofi_sens_ode_{variant}(xs, p, ss, P, k[st], dk[st]);
        }}
        for (int i = 0; i < {U}NX; ++i) {{
            /* rk4's operations one at a time, so that no compiler fuses them. */
            double acc = 2 * k[1][i];
            acc = k[0][i] + acc;
            acc = acc + 2 * k[2][i];
            acc = acc + k[3][i];
            acc = h6 * acc;
            xn[i] = x[i] + acc;
        }}
        for (int i = 0; i < NS; ++i) sn[i] = S[i] + h6 * (dk[0][i] + 2 * dk[1][i] + 2 * dk[2][i] + dk[3][i]);
        for (int i = 0; i < {U}NX; ++i) {{
            if (!isfinite(xn[i])) return (int)(n + 1);
        }}
        for (int i = 0; i < NS; ++i) {{
            if (!isfinite(sn[i])) return (int)(n + 1);
        }}
        x = xn;
        S = sn;
    }}
    return 0;
}}
"""

DISPATCH = """\
#if defined(__GNUC__) && defined(__x86_64__)
#define WEROFI_SENS_X86 1
typedef double werofi_v4 __attribute__((vector_size(4 * sizeof(double))));
typedef double werofi_v8 __attribute__((vector_size(8 * sizeof(double))));
#if defined(__clang__)
#define WEROFI_NO_CONTRACT /* Clang contracts within one expression only: one operation per statement */
#else
#define WEROFI_NO_CONTRACT , optimize("fp-contract=off")
#endif
#else
#define WEROFI_SENS_X86 0
#endif

{base}
#if WEROFI_SENS_X86
{avx2}
{avx512}
#endif

int {P}simulate_sens(const double *x0, const double *S0, const double *p, const double *P, double h,
                         long n_steps, double *traj, double *straj) {{
    /* {U}SENS_ISA=base|avx2 caps the instruction set (tests compare the variants). */
    const char *isa = getenv("{U}SENS_ISA");
    const int cap = !isa ? 2 : !strcmp(isa, "base") ? 0 : !strcmp(isa, "avx2") ? 1 : 2;
#if WEROFI_SENS_X86
    if (cap >= 2 && __builtin_cpu_supports("avx512f"))
        return {P}sim_sens_avx512(x0, S0, p, P, h, n_steps, traj, straj);
    if (cap >= 1 && __builtin_cpu_supports("avx2")) return {P}sim_sens_avx2(x0, S0, p, P, h, n_steps, traj, straj);
#endif
    (void)cap;
    return {P}sim_sens_base(x0, S0, p, P, h, n_steps, traj, straj);
}}

{marker}
void {P}marker_sens(long n, const double *xs, const double *Ss, const double *p, const double *P, double *pos,
                        double *dpos, double *vel, double *dvel, double *speed, double *dspeed) {{
    enum {{ K = {U}SENS_K, NS = {U}SENS_NX * {U}SENS_K }};
    for (long i = 0; i < n; ++i) {{
        werofi_sens_marker(xs + i * {U}NX, p, Ss + i * NS, P, pos + 2 * i, dpos + 2 * K * i, vel + 2 * i,
                           dvel + 2 * K * i, speed + i, dspeed + K * i);
    }}
}}
"""


def sources(
    rk4: ca.Function,
    sens: Sensitivity,
    layout_comment: str,
    names: list[str],
    name: str,
    prefix: str,
    extra: tuple[str, str] = ("", ""),
) -> tuple[str, str]:
    """(<name>_sim.h, <name>_sim.c) for the generated ``rk4`` and the sensitivity code ``sens``.

    ``extra``: (declarations, definitions) of more loops over states, after the marker's (frames.py).

    ``names`` are the parameter names in the order of p (for the header's comment); ``name``
    is the file stem of the CasADi C (``<name>.h``) and ``prefix`` that of every symbol.
    """
    ids = {"P": prefix, "U": prefix.upper(), "name": name}
    nx, np_ = rk4.nnz_in(0), rk4.nnz_in(1)
    sizes = {
        "sz_arg": max(rk4.sz_arg(), 1),
        "sz_res": max(rk4.sz_res(), 1),
        "sz_iw": max(rk4.sz_iw(), 1),
        "sz_w": max(rk4.sz_w(), 1),
    }
    idx = sens.parameters
    header = layout_comment + HEADER.format(
        **ids,
        nx=nx,
        np=np_,
        lanes=sens.lanes,
        n_mech=sens.n_mech,
        n_sens=len(idx),
        sens_idx=f"{idx[0]} .. {idx[-1]}" if idx == tuple(range(idx[0], idx[-1] + 1)) else ", ".join(map(str, idx)),
        sens_names=", ".join(names[i] for i in idx),
        extra=extra[0],
    )
    loops = {
        v: sens.stage_c[v] + "\n" + LOOP.format(**ids, variant=v, attribute=_attribute(sens.stage_c[v]))
        for v in ("base", "avx2", "avx512")
    }
    sim = SOURCE.format(**ids, **sizes) + "\n" + DISPATCH.format(**ids, **loops, marker=sens.marker_c)
    return header, layout_comment + sim + extra[1]


def _attribute(stage_c: str) -> str:
    """The stage function's attribute (its target), repeated on its loop so that it inlines."""
    head = stage_c.split("static void", 1)[0].strip()
    return head + " " if head else ""
