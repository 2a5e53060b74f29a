"""A tiny C program that times the generated ``werofi_casadi_ode`` and ``werofi_simulate`` with no Python in the loop.

Timing the CasADi external from Python would mostly measure the call
machinery (argument checks, DM conversion), several times the cost of the
~1200 instructions of the right-hand side itself. So the harness is compiled
with the same ``gcc -O3`` the runtime uses, against generated/werofi.c and
generated/werofi_sim.c, and times the calls with clock_gettime(CLOCK_MONOTONIC).
It prints one line per repeat; the caller takes the median and minimum.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

SOURCE = r"""
#include <stdio.h>
#include <stdlib.h>
#include <time.h>
#include "werofi.h"
#include "werofi_sim.h"

static double now_ns(void) {
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec * 1e9 + (double)ts.tv_nsec;
}

static const double X[WEROFI_NX] = {%(x)s};
static const double X0[WEROFI_NX] = {%(x0)s};
static const double P[WEROFI_NP] = {%(p)s};

int main(void) {
    casadi_int n_arg, n_res, n_iw, n_w;
    werofi_casadi_ode_work(&n_arg, &n_res, &n_iw, &n_w);
    const casadi_real **arg = calloc(n_arg > 2 ? n_arg : 2, sizeof(*arg));
    casadi_real **res = calloc(n_res > 1 ? n_res : 1, sizeof(*res));
    casadi_int *iw = calloc(n_iw > 1 ? n_iw : 1, sizeof(*iw));
    casadi_real *w = calloc(n_w > 1 ? n_w : 1, sizeof(*w));
    double xdot[WEROFI_NX];
    double *traj = malloc(sizeof(double) * WEROFI_NX * %(steps)d);
    volatile double sink = 0;  /* keeps the results observable */
    arg[0] = X; arg[1] = P; res[0] = xdot;
    for (long i = 0; i < %(warm)d; ++i) werofi_casadi_ode(arg, res, iw, w, 0);  /* warm caches and clocks */
    /* ode and simulate repeats alternate, so a burst of load on the machine hits both alike. */
    for (int r = 0; r < %(repeats)d; ++r) {
        double t0 = now_ns();
        for (long i = 0; i < %(calls)d; ++i) {
            werofi_casadi_ode(arg, res, iw, w, 0);
            sink += xdot[7];
        }
        printf("ode %%.6f\n", (now_ns() - t0) / %(calls)d);
        t0 = now_ns();
        if (werofi_simulate(X0, P, %(h).17g, %(steps)d, traj)) { fprintf(stderr, "integration failed\n"); return 1; }
        printf("sim %%.6f\n", (now_ns() - t0));
        sink += traj[WEROFI_NX * %(steps)d - 1];
    }
    printf("xdot");
    for (int i = 0; i < WEROFI_NX; ++i) printf(" %%.17g", xdot[i]);
    printf("\n");
    free(arg); free(res); free(iw); free(w); free(traj);
    return sink != sink;  /* 0 unless NaN */
}
"""


@dataclass(frozen=True)
class HarnessResult:
    ode_ns: list[float]  # ns per ode call, one entry per repeat
    sim_ns: list[float]  # ns per werofi_simulate call of ``steps`` steps, one entry per repeat
    steps: int
    xdot: np.ndarray  # ode at the fixed state, from the C, to check against Python
    compile_s: float


def _literal(v: np.ndarray) -> str:
    return ", ".join(f"{float(a):.17g}" for a in v)


def run(
    generated: Path,
    x: np.ndarray,
    x0: np.ndarray,
    p: np.ndarray,
    h: float,
    steps: int,
    calls: int = 20000,
    repeats: int = 41,
) -> HarnessResult:
    """Compile and run the harness: ``ode`` at ``x`` (``calls`` per repeat), ``werofi_simulate`` from ``x0``.

    Each of the ``repeats`` rounds times ``calls`` ode calls, then one simulate call of ``steps`` steps.
    """
    cc = os.environ.get("CC", "gcc")
    if shutil.which(cc) is None:
        raise RuntimeError(f"no C compiler '{cc}' on PATH")
    src = SOURCE % {
        "x": _literal(x),
        "x0": _literal(x0),
        "p": _literal(p),
        "h": h,
        "steps": steps,
        "calls": calls,
        "repeats": repeats,
        "warm": calls // 10,
    }
    with tempfile.TemporaryDirectory(prefix="werofi_bench_") as tmp:
        main_c, exe = Path(tmp) / "harness.c", Path(tmp) / "harness"
        main_c.write_text(src)
        cmd = [
            cc,
            "-O3",
            f"-I{generated}",
            str(main_c),
            str(generated / "werofi.c"),
            str(generated / "werofi_sim.c"),
            "-o",
            str(exe),
            "-lm",
        ]
        start = time.perf_counter()
        subprocess.run(cmd, check=True, capture_output=True, text=True)
        compile_s = time.perf_counter() - start
        out = subprocess.run([str(exe)], check=True, capture_output=True, text=True).stdout
    ode_ns, sim_ns, xdot = [], [], np.array([])
    for line in out.splitlines():
        key, *vals = line.split()
        if key == "ode":
            ode_ns.append(float(vals[0]))
        elif key == "sim":
            sim_ns.append(float(vals[0]))
        elif key == "xdot":
            xdot = np.array([float(v) for v in vals])
    return HarnessResult(ode_ns, sim_ns, steps, xdot, compile_s)
