"""``python -m bench`` (``make bench``): how fast the compiled model is, next to baselines from the same run.

Every timing is printed next to a baseline measured in this run, as the ratio
baseline / werofi_cg (> 1: werofi_cg is faster). The baseline is the route a
``sympy.physics.mechanics`` user would take: the same M, F and CPG equations
lambdified with NumPy (bench/baseline.py) and integrated with
``scipy.integrate.solve_ivp``. The bench only reports; it never asserts on a
timing. It does refuse to time a baseline that computes something else: the
lambdified right-hand side must agree with the compiled ``ode`` to 1e-9 first.

The nine-experiment identification (bench/identify_bench.py; ``--only identify``
runs it alone) is timed against ``scipy.optimize.least_squares`` on the same
compiled simulator, whose residuals must first equal the CasADi ones to 1e-9; Ipopt on
the whole NLP is timed next to the default trust region. The diagnosis
(bench/diagnose_bench.py; ``--only diagnose``) ranks six effects and refits the top three
on nine runs with a hidden current, against refitting every effect.

Results also go to out/bench.json (raw samples, medians and minima), merged into its existing keys.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import casadi as ca
import numpy as np
import scipy
import sympy as sp
from scipy.integrate import solve_ivp

import werofi_cg
from bench import diagnose_bench, harness, identify_bench, sweep_bench, swim_bench
from bench.baseline import lambdified_rhs
from bench.table import BLANK, row, table, yes
from bench.timing import fmt_ratio, fmt_time, from_seconds, measure
from codegen.derive import derive
from codegen.fish import WEROFI
from werofi_cg.model import build
from werofi_cg.model.compiled import CompiledModel, compiled
from werofi_cg.model.simulation import experiment_params, initial_state

ROOT = Path(__file__).resolve().parents[1]
STEP = 1 / 300  # s, the runtime's default RK4 step
DURATION = 10.0  # s, one swim
N_STEPS = round(DURATION / STEP)
BATCH = 1000
IVP = {"method": "RK45", "rtol": 1e-8, "atol": 1e-10}
#: A solve_ivp swim projected to take longer than this is shortened and its time scaled to 10 s.
IVP_BUDGET_S = 30.0
AGREE_TOL = 1e-9
#: Targets from the issue, printed for context (never asserted).
TARGETS = {"swim_10s_s": 1e-3, "swim_speedup_vs_baseline": 1000.0, "codegen_s": 20.0}

Rhs = Callable[[float, np.ndarray, np.ndarray], np.ndarray]


def _rel_err(a: np.ndarray, b: np.ndarray) -> float:
    # Relative to the magnitude but not below 1: some components (dX at rest) are exactly 0.
    return float(np.max(np.abs(a - b) / np.maximum(1.0, np.abs(a))))


def random_params(model: CompiledModel, rng: np.random.Generator) -> np.ndarray:
    """Parameters drawn inside the identification bounds (so every effect is switched on), others jittered."""
    values = {}
    for name, info in model.param_info.items():
        if info.lower is not None and info.upper is not None and math.isfinite(info.lower + info.upper):
            values[name] = rng.uniform(info.lower, info.upper)
        elif name in ("b1", "b2", "marker_y"):
            values[name] = rng.uniform(-0.3, 0.3)
        else:
            values[name] = info.default * rng.uniform(0.8, 1.2)
    return model.params(**values)


def random_state(rng: np.random.Generator) -> np.ndarray:
    # Angles large enough that beta/2 falls on both sides of the sinc series switch-over (0.5).
    x = np.concatenate(
        [
            rng.uniform(-1, 1, 4),
            rng.uniform(-2, 2, 4),
            rng.uniform(-np.pi, np.pi, 2),
            rng.uniform(0, 1.2, 2),
            rng.uniform(-3, 3, 2),
        ]
    )
    return x


def check_agreement(model: CompiledModel, rhs: Rhs, p: np.ndarray, x_fixed: np.ndarray) -> dict[str, object]:
    """Max relative difference between the lambdified RHS and the compiled ode; raises above AGREE_TOL."""
    ode = model.function("ode")
    rng = np.random.default_rng(20240611)
    cases = [("swim state (t = 5 s), default p", x_fixed, p)]
    cases += [(f"random state {k}, default p", random_state(rng), p) for k in range(3)]
    cases += [(f"random state {k}, random p", random_state(rng), random_params(model, rng)) for k in range(3)]
    errors = {}
    for label, x, pk in cases:
        errors[label] = _rel_err(np.asarray(ode(x, pk)).ravel(), rhs(0.0, x, pk))
    worst = max(errors.values())
    if not worst <= AGREE_TOL:
        raise SystemExit(
            f"bench: the lambdified baseline disagrees with the compiled ode "
            f"(max relative difference {worst:.3g} > {AGREE_TOL:g}); not timing it: {errors}"
        )
    return {"tolerance": AGREE_TOL, "max_rel_diff": worst, "cases": errors}


def mean_marker_speed(model: CompiledModel, states: np.ndarray, p: np.ndarray, last: float) -> float:
    """Mean marker speed over the last ``last`` seconds of states on the STEP grid (trapezoid rule)."""
    n = round(last / STEP) + 1
    _, _, speed = model.function("marker").map(n)(states[-n:].T, p)
    v = np.asarray(speed).ravel()
    return float(np.sum((v[1:] + v[:-1]) / 2) * STEP / last)


def baseline_swim(
    model: CompiledModel, rhs: Rhs, x0: np.ndarray, p: np.ndarray, compiled_states: np.ndarray
) -> dict[str, object]:
    """solve_ivp on the lambdified RHS over 10 s (or a shorter swim scaled to 10 s), and its agreement."""
    probe_t = 1.0  # also the warm-up
    start = time.perf_counter()
    solve_ivp(rhs, (0.0, probe_t), x0, args=(p,), **IVP)
    projected = (time.perf_counter() - start) * DURATION / probe_t
    n = N_STEPS if projected <= IVP_BUDGET_S else max(300, round(N_STEPS * IVP_BUDGET_S / projected))
    t_end = n * STEP
    # t_eval on the RK4 grid (interpolated by solve_ivp, it does not change its steps) so both can be compared.
    t_eval = np.linspace(0.0, t_end, n + 1)
    repeats = max(1, min(3, int(IVP_BUDGET_S // max(projected * t_end / DURATION, 1e-9))))
    times, sol = [], None
    for _ in range(repeats):
        start = time.perf_counter()
        sol = solve_ivp(rhs, (0.0, t_end), x0, t_eval=t_eval, args=(p,), **IVP)
        times.append(time.perf_counter() - start)
    if sol is None or sol.status != 0:
        raise SystemExit(f"bench: solve_ivp failed: {getattr(sol, 'message', '')}")
    scale = DURATION / t_end
    ivp_states = sol.y.T
    rk4_states = np.vstack([x0, compiled_states[:n]])
    last = min(1.0, t_end / 2)
    u_ivp = mean_marker_speed(model, ivp_states, p, last)
    u_rk4 = mean_marker_speed(model, rk4_states, p, last)
    pos_ivp, pos_rk4 = ivp_states[-1, :2], rk4_states[-1, :2]
    return {
        "settings": IVP,
        "simulated_s": t_end,
        "scaled_to_10s": scale != 1.0,
        "scale": scale,
        "projected_10s_s": projected,
        "nfev": int(sol.nfev),
        "timing": from_seconds([t * scale for t in times]).as_dict(),
        "raw_seconds": times,
        "final_position_ivp": pos_ivp.tolist(),
        "final_position_rk4": pos_rk4.tolist(),
        "final_position_diff_m": float(np.linalg.norm(pos_ivp - pos_rk4)),
        "distance_swum_m": float(np.linalg.norm(pos_rk4 - x0[:2])),
        "mean_speed_window_s": last,
        "mean_speed_ivp": u_ivp,
        "mean_speed_rk4": u_rk4,
        "mean_speed_rel_diff": abs(u_ivp - u_rk4) / abs(u_ivp),
    }


def batch(model: CompiledModel, repeats: int = 5) -> dict[str, object]:
    """1000 10-s swims at 1..3 Hz: two threads (the C loop releases the GIL) against one thread, same code."""
    freqs = np.linspace(1.0, 3.0, BATCH)
    ps = [experiment_params(model, float(f), 0.085, 0.0) for f in freqs]
    x0s = [initial_state(model, p) for p in ps]

    def one(i: int) -> tuple[np.ndarray, int]:
        traj, failed = model.simulate_steps(x0s[i], ps[i], STEP, N_STEPS)
        # A copy of the end state only: a view would keep all 1000 trajectories (336 MB) alive, and every
        # swim would then pay for fresh pages from the kernel instead of reusing the freed buffer.
        return traj[-1].copy(), failed

    def serial() -> list[tuple[np.ndarray, int]]:
        return [one(i) for i in range(BATCH)]

    def parallel() -> list[tuple[np.ndarray, int]]:
        with ThreadPoolExecutor(2) as pool:
            return list(pool.map(one, range(BATCH)))

    t_ser, t_par, res_ser, res_par = [], [], [], []
    for _ in range(repeats):  # interleaved, so drift in the machine's speed hits both alike
        for fn, times in ((serial, t_ser), (parallel, t_par)):
            start = time.perf_counter()
            res = fn()
            times.append(time.perf_counter() - start)
            (res_ser if fn is serial else res_par).append(res)
    same = all(np.array_equal(a[0], b[0]) for a, b in zip(res_ser[-1], res_par[-1], strict=True))
    failures = sum(1 for _, failed in res_par[-1] if failed)
    s_ser, s_par = from_seconds(t_ser), from_seconds(t_par)
    return {
        "swims": BATCH,
        "frequencies_hz": [1.0, 3.0],
        "threads": 2,
        "serial": s_ser.as_dict(),
        "parallel": s_par.as_dict(),
        "speedup": s_ser.median / s_par.median,
        "speedup_of_minima": s_ser.min / s_par.min,
        "per_swim_parallel_s": s_par.median / BATCH,
        "per_swim_serial_s": s_ser.median / BATCH,
        "results_identical": same,
        "failed_swims": failures,
        "cpus_available": len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count(),
    }


def codegen_timing(repeats: int = 3) -> dict[str, object]:
    """Wall time of ``python -m codegen --out <tmp>`` (a fresh process, imports included) and of gcc on its output."""
    env = dict(
        os.environ,
        PYTHONPATH=os.pathsep.join([str(ROOT / "src"), os.environ.get("PYTHONPATH", "")]),
        PYTHONHASHSEED="0",
    )  # as the Makefile sets it, so the output is reproducible
    cc = os.environ.get("CC", "gcc")
    cg, comp, same = [], [], []
    reference = json.loads((ROOT / "generated" / "manifest.json").read_text()).get("c_sha256")
    for _ in range(repeats):
        with tempfile.TemporaryDirectory(prefix="werofi_codegen_") as tmp:
            out = Path(tmp)
            start = time.perf_counter()
            subprocess.run(
                [sys.executable, "-m", "codegen", "--out", str(out)],
                cwd=ROOT,
                env=env,
                check=True,
                capture_output=True,
                text=True,
            )
            cg.append(time.perf_counter() - start)
            start = time.perf_counter()
            subprocess.run(
                [
                    cc,
                    *build.CFLAGS,
                    f"-I{out}",
                    str(out / "werofi.c"),
                    str(out / "werofi_sim.c"),
                    "-o",
                    str(out / "libwerofi.so"),
                    "-lm",
                ],
                check=True,
                capture_output=True,
                text=True,
            )
            comp.append(time.perf_counter() - start)
            same.append(json.loads((out / "manifest.json").read_text()).get("c_sha256") == reference)
    s_cg, s_cc = from_seconds(cg), from_seconds(comp)
    return {
        "codegen": s_cg.as_dict(),
        "gcc": s_cc.as_dict(),
        "total_median_s": s_cg.median + s_cc.median,
        "gcc_flags": list(build.CFLAGS),
        "matches_generated": all(same),
    }


def _cpus() -> int:
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)


def _header(cpus: int) -> None:
    print()
    print(
        f"werofi_cg bench  ({platform.machine()}, {cpus} CPUs, Python {platform.python_version()}, "
        f"SymPy {sp.__version__}, CasADi {ca.__version__}, SciPy {scipy.__version__}, NumPy {np.__version__})"
    )
    print(
        "Timings are medians over repeats, minima in (); time.perf_counter, the C harness clock_gettime; raw "
        "samples in the JSON.\nratio = median baseline / median werofi_cg (> 1: werofi_cg faster); against a "
        "target, target / measured (> 1: met).\n"
    )


def _write_json(path: Path, result: dict[str, object]) -> None:
    """Merge ``result`` into the JSON at ``path`` (its other keys are kept, e.g. from a full run)."""
    merged: dict[str, object] = {}
    if path.exists():
        try:
            merged = json.loads(path.read_text())
        except json.JSONDecodeError:
            merged = {}
    merged.update(result)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(merged, indent=1) + "\n")


def _identify_report(ident: dict[str, object]) -> str:
    notes = identify_bench.notes(ident)
    return "\n" + identify_bench.param_table(ident) + "\n\n" + "\n".join(notes)


def identify_only(json_path: Path) -> int:
    """``python -m bench --only identify``: the nine-experiment fit against least_squares, nothing else."""
    wall = time.perf_counter()
    model = compiled()
    print("bench: nine-experiment identification (werofi_cg vs least_squares) ...", flush=True)
    ident = identify_bench.run(model)
    _header(_cpus())
    print(table(identify_bench.rows(ident)))
    print(_identify_report(ident))
    ident["bench_wall_s"] = time.perf_counter() - wall
    _write_json(json_path, {"identify": ident})
    print(f"\nwrote {json_path} (key 'identify'; bench took {ident['bench_wall_s']:.0f} s)")
    return 0


def diagnose_only(json_path: Path) -> int:
    """``python -m bench --only diagnose``: ranking six effects and confirming three, nothing else."""
    wall = time.perf_counter()
    diag = diagnose_bench.run()
    _header(_cpus())
    print(table(diagnose_bench.rows(diag)))
    print("\n" + "\n".join(diagnose_bench.notes(diag)))
    diag["bench_wall_s"] = time.perf_counter() - wall
    _write_json(json_path, {"diagnose": diag})
    print(f"\nwrote {json_path} (key 'diagnose'; bench took {diag['bench_wall_s']:.0f} s)")
    return 0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m bench", description=__doc__.splitlines()[0])
    parser.add_argument("--json", type=Path, default=ROOT / "out" / "bench.json", help="where to write the results")
    parser.add_argument(
        "--only",
        choices=("identify", "diagnose"),
        help="run one part only: identify = the nine-experiment fit against least_squares; "
        "diagnose = ranking six effects and confirming three",
    )
    args = parser.parse_args(argv)
    if args.only == "identify":
        return identify_only(args.json)
    if args.only == "diagnose":
        return diagnose_only(args.json)
    wall = time.perf_counter()
    model = compiled()
    p = experiment_params(model, 2.0, 0.085, 0.0)  # the paper's 2 Hz, 8.5 cm swim
    x0 = initial_state(model, p)
    swim_states, failed = model.simulate_steps(x0, p, STEP, N_STEPS)
    if failed:
        raise SystemExit(f"bench: the reference swim failed at step {failed}")
    # A mid-swim state: the tail is bent, so the RHS is timed on the path a swim takes, not at rest.
    x_fixed = swim_states[N_STEPS // 2 - 1]

    print("bench: deriving the model with SymPy and lambdifying the baseline ...", flush=True)
    start = time.perf_counter()
    rhs = lambdified_rhs(derive(WEROFI))
    lambdify_s = time.perf_counter() - start
    agreement = check_agreement(model, rhs, p, x_fixed)

    # 1. One RHS evaluation and one RK4 step, in C without Python, and the lambdified RHS.
    print("bench: RHS timings (C harness, lambdify) ...", flush=True)
    hres = harness.run(build.generated_dir(), x_fixed, x0, p, STEP, N_STEPS)
    harness_err = _rel_err(hres.xdot, np.asarray(model.function("ode")(x_fixed, p)).ravel())
    c_ode = from_seconds([ns * 1e-9 for ns in hres.ode_ns], 20000)
    c_swim = from_seconds([ns * 1e-9 for ns in hres.sim_ns])
    c_step = from_seconds([ns * 1e-9 / N_STEPS for ns in hres.sim_ns], N_STEPS)
    ode_fn = model.function("ode")
    py_ode = measure(lambda: ode_fn(x_fixed, p), number=2000, repeats=7)
    lam = measure(lambda: rhs(0.0, x_fixed, p), number=200, repeats=7)

    # 2. One 10 s swim.
    print("bench: one 10 s swim (simulate_steps, solve_ivp baseline) ...", flush=True)
    swim = measure(lambda: model.simulate_steps(x0, p, STEP, N_STEPS), number=1, repeats=30, warmup=3)
    # The public call: parameters, start state, the C loop, the marker track, the measures.
    public = measure(lambda: werofi_cg.simulate(duration=DURATION, step=STEP), number=1, repeats=30, warmup=3)
    ivp = baseline_swim(model, rhs, x0, p, swim_states)
    ivp_med = float(ivp["timing"]["median_s"])

    print("bench: swims at the tolerance-controlled step (bench/swim_bench.py) ...", flush=True)
    tol_swims = swim_bench.run(model)

    # 3. A batch on both cores.
    print(f"bench: {BATCH} swims, 2 threads vs 1 ...", flush=True)
    bat = batch(model)

    # 4. make codegen.
    print("bench: python -m codegen and gcc ...", flush=True)
    cgt = codegen_timing()

    # 5. The nine-experiment identification (bench/identify_bench.py).
    print("bench: nine-experiment identification (werofi_cg vs least_squares) ...", flush=True)
    ident = identify_bench.run(model)
    print("bench: diagnosis of a hidden current (bench/diagnose_bench.py) ...", flush=True)
    diag = diagnose_bench.run()
    print("bench: sweep throughput and LocalCluster scaling (bench/sweep_bench.py) ...", flush=True)
    swp = sweep_bench.run()

    # 6. Operation counts.
    counts = model.manifest["operation_counts"]
    ns_per_instr = c_ode.median * 1e9 / counts["ode_instructions"]

    scaled = " (scaled)" if ivp["scaled_to_10s"] else ""
    ser_med, par_med = bat["serial"]["median_s"], bat["parallel"]["median_s"]
    cg_med, cc_med, total = cgt["codegen"]["median_s"], cgt["gcc"]["median_s"], cgt["total_median_s"]
    ivp_ref = f"solve_ivp RK45 + lambdify {fmt_time(ivp_med)}{scaled}"
    lam_ref = f"lambdify+NumPy RHS {fmt_time(lam.median)}"
    speedup = ivp_med / swim.median
    total_min = cgt["codegen"]["min_s"] + cgt["gcc"]["min_s"]
    rows = [
        row("RHS: ode in C (harness, no Python)", c_ode.median, c_ode.min, lam_ref, lam.median / c_ode.median),
        row(
            "RK4 step: werofi_simulate in C (4 RHS)",
            c_step.median,
            c_step.min,
            f"4 x lambdify RHS {fmt_time(4 * lam.median)}",
            4 * lam.median / c_step.median,
        ),
        row("RHS: ode via ca.external from Python", py_ode.median, py_ode.min, lam_ref, lam.median / py_ode.median),
        BLANK,
        *swim_bench.rows(tol_swims, ivp_med, ivp_ref),
        BLANK,
        row(
            "10 s swim (3000 steps at 1/300 s): simulate_steps",
            swim.median,
            swim.min,
            ivp_ref,
            speedup,
            f">= 1000x: {yes(speedup >= TARGETS['swim_speedup_vs_baseline'])}",
        ),
        row(
            "10 s swim vs target",
            swim.median,
            swim.min,
            "target 1 ms",
            TARGETS["swim_10s_s"] / swim.median,
            f"< 1 ms: {yes(swim.median < TARGETS['swim_10s_s'])}",
        ),
        row("10 s swim in C only (harness)", c_swim.median, c_swim.min, ivp_ref, ivp_med / c_swim.median),
        row(
            "10 s swim: werofi_cg.simulate(step=1/300)",
            public.median,
            public.min,
            f"bare simulate_steps {fmt_time(swim.median)}",
            swim.median / public.median,
            f"{public.median / swim.median:.2f}x the C call, <= 1.2x: {yes(public.median <= 1.2 * swim.median)}",
        ),
        row(
            "  simulate() against the baseline",
            public.median,
            public.min,
            ivp_ref,
            ivp_med / public.median,
            f">= 1000x: {yes(ivp_med / public.median >= TARGETS['swim_speedup_vs_baseline'])}",
        ),
        BLANK,
        row(
            f"{BATCH} swims x 10 s at 1/300 s: ThreadPoolExecutor(2)",
            par_med,
            bat["parallel"]["min_s"],
            f"same, serial on 1 core {fmt_time(ser_med)}",
            bat["speedup"],
            "(parallel speed-up)",
        ),
        row(
            "  per swim in the batch",
            bat["per_swim_parallel_s"],
            bat["parallel"]["min_s"] / BATCH,
            f"serial {fmt_time(bat['per_swim_serial_s'])}",
            bat["speedup"],
            f"(min/min: {fmt_ratio(bat['speedup_of_minima'])})",
        ),
        BLANK,
        row(
            "codegen: python -m codegen (subprocess)",
            cg_med,
            cgt["codegen"]["min_s"],
            "target 20 s (make codegen)",
            TARGETS["codegen_s"] / cg_med,
        ),
        row("  gcc -O3 of generated C", cc_med, cgt["gcc"]["min_s"], "", None),
        row(
            "  make codegen total (codegen + gcc)",
            total,
            total_min,
            "target 20 s",
            TARGETS["codegen_s"] / total,
            f"< 20 s: {yes(total < TARGETS['codegen_s'])}",
        ),
    ]
    rows += [BLANK, *identify_bench.rows(ident), BLANK, *diagnose_bench.rows(diag), BLANK, *sweep_bench.rows(swp)]
    _header(bat["cpus_available"])
    print(table(rows))
    n_batch, n_cg = len(bat["serial"]["samples_s"]), len(cgt["codegen"]["samples_s"])
    sim_s = ivp["simulated_s"]
    notes = [
        f"Repeats: C ode {len(hres.ode_ns)} x 20000 calls and C swim {len(hres.sim_ns)}, alternating; "
        f"ca.external 7 x 2000; lambdify RHS 7 x 200;",
        f"  simulate_steps 30; solve_ivp {len(ivp['raw_seconds'])} ({sim_s:.4g} s simulated{scaled}); "
        f"batch {n_batch} each way, interleaved; codegen/gcc {n_cg}.",
        "Baseline: the lambdified M_h, F_h, CPG RHS (SymPy CSE, definitions evaluated once), np.linalg.solve, "
        "R(Theta) A;",
        f"  solve_ivp method={IVP['method']} rtol={IVP['rtol']:g} atol={IVP['atol']:g}: {ivp['nfev']} RHS "
        f"evaluations over {sim_s:.4g} s; SymPy derivation + lambdify took {lambdify_s:.1f} s (not timed above).",
        f"Agreement (checked before timing): lambdified RHS vs compiled ode, max relative difference "
        f"{agreement['max_rel_diff']:.2g} over {len(agreement['cases'])} states (tol {AGREE_TOL:g});",
        f"  C harness vs ca.external {harness_err:.2g}.",
        f"Same problem: after {sim_s:.4g} s the RK4 (h = 1/300 s) and solve_ivp head positions differ by "
        f"{ivp['final_position_diff_m']:.3g} m (of {ivp['distance_swum_m']:.3g} m swum);",
        f"  mean marker speed over the last {ivp['mean_speed_window_s']:g} s: {ivp['mean_speed_rk4']:.6g} (RK4) vs "
        f"{ivp['mean_speed_ivp']:.6g} m/s (solve_ivp), relative difference {ivp['mean_speed_rel_diff']:.2g}.",
        f"Batch: frequencies 1..3 Hz via p nu1 = nu2, 2 threads on {bat['cpus_available']} CPUs; threaded and "
        f"serial end states identical: {bat['results_identical']}; failed swims: {bat['failed_swims']}.",
        f"codegen output matches generated/ (c_sha256): {cgt['matches_generated']}.",
        "Operation counts (generated/manifest.json): " + ", ".join(f"{k} = {v}" for k, v in counts.items()) + ";",
        f"  ns per CasADi instruction = {c_ode.median * 1e9:.4g} ns / {counts['ode_instructions']} = "
        f"{ns_per_instr:.3g} ns (callgrind-free estimate).",
        "Targets (issue): a 10 s swim under 1 ms and >= 1000x faster than lambdify + solve_ivp; codegen under 20 s.",
    ]
    print("\n" + "\n".join(notes))
    print(_identify_report(ident))
    print("\n" + "\n".join(diagnose_bench.notes(diag)))
    print("\n" + "\n".join(sweep_bench.notes(swp)))

    result = {
        "environment": {
            "machine": platform.machine(),
            "cpus": bat["cpus_available"],
            "python": platform.python_version(),
            "sympy": sp.__version__,
            "casadi": ca.__version__,
            "scipy": scipy.__version__,
            "numpy": np.__version__,
            "c_sha256": model.manifest.get("c_sha256"),
        },
        "targets": TARGETS,
        "agreement": agreement | {"harness_vs_external": harness_err},
        "rhs": {
            "c_ode": c_ode.as_dict(),
            "c_rk4_step": c_step.as_dict(),
            "python_external_ode": py_ode.as_dict(),
            "lambdify": lam.as_dict(),
            "speedup_c_ode_vs_lambdify": lam.median / c_ode.median,
            "speedup_c_rk4_step_vs_4_lambdify": 4 * lam.median / c_step.median,
            "harness_compile_s": hres.compile_s,
        },
        "swim_10s": {
            "simulate_steps": swim.as_dict(),
            "c_only": c_swim.as_dict(),
            "solve_ivp": ivp,
            "speedup_vs_solve_ivp": ivp_med / swim.median,
            "speedup_c_only_vs_solve_ivp": ivp_med / c_swim.median,
            "steps": N_STEPS,
            "step_s": STEP,
        },
        "batch": bat,
        "tolerance_step": tol_swims,
        "codegen": cgt,
        "operation_counts": counts,
        "ns_per_instruction": ns_per_instr,
        "lambdify_setup_s": lambdify_s,
        "identify": ident,
        "diagnose": diag,
        "sweep": swp,
        "bench_wall_s": time.perf_counter() - wall,
    }
    _write_json(args.json, result)
    print(f"\nwrote {args.json} (bench took {result['bench_wall_s']:.0f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
