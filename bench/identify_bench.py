"""The issue's nine-experiment identification, timed against ``scipy.optimize.least_squares``.

Data: ``make_dataset`` with the nine identify runs of ``paper_preset()`` (30 s each, RK4
step 1/300 s, 50 Hz, 1 mm position noise, seed 0) at the parameters TRUTH, written into a
temporary folder and read back with ``load_dataset``. Fits, baseline and evaluation costs
all simulate each experiment at the step the fit picks for it (``fit_steps``: the step rule
of ``runs.tolerance_step`` at the start values, default --tol).

werofi_cg: ``Identification(verbose=False).fit(dataset)`` (Eq. 22 by the trust-region
Gauss-Newton of trust_region.py; residuals from ``werofi_simulate``, Jacobians from the
compiled forward sensitivities ``werofi_simulate_sens``), ``objective="lsq"`` for the
apples-to-apples comparison, Eq. 22 by Ipopt on the whole NLP (``solver="ipopt"``, the same
compiled Jacobians through a CasADi Callback), and the same l1 fit by the route before the
compiled sensitivities (problem.py's "casadi" route: the ``rk4`` mapaccum differentiated by
CasADi), measured in the same run. All start from the Table III values (the defaults of
Identification). The wall time is the whole ``fit()`` call (set-up, solver, the uncertainty
assessment); ``solve_seconds_`` is the solver alone. Residual and Jacobian costs, and the
profile that bounds them: bench/identify_costs.py.

Baseline: the route without CasADi's derivatives. ``least_squares(method="trf",
jac="2-point", bounds=MODEL.md Sec. 4, x_scale=start)`` on the same compiled simulator:
each residual evaluation runs ``model.simulate_steps`` once per experiment (one C call,
serial), samples the states with ``Setup.sample``, takes the marker track with
``werofi_cg.swim.marker_track`` and the speed with the same ``velocity_operator`` the
measured track went through; the residual vector is ``sqrt(w / T) * (v_meas - v_sim)``
so that its squared norm is the ``lsq`` objective. It must equal the CasADi residuals
Function of ``Identification.build`` at the start and at the truth to AGREE_TOL before
anything is timed.

If the baseline would run past BASELINE_BUDGET_S its ``max_nfev`` is capped; the result
then says so, with the cost per residual evaluation and the total extrapolated to
least_squares' own default ``max_nfev`` (100 n). Nothing here asserts on a timing.
"""

from __future__ import annotations

import hashlib
import inspect
import math
import os
import tempfile
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import casadi as ca
import numpy as np
from scipy.optimize import least_squares

from bench import identify_costs
from bench.table import Row, row, table, yes
from bench.timing import fmt_ratio, fmt_time, measure
from werofi_cg.identify import problem as problem_module
from werofi_cg.identify.fit import SPEED_EPS, Bounds, Identification, free_bounds
from werofi_cg.identify.problem import Problem, build_problem
from werofi_cg.identify.runs import Setup, setup, tolerance_step
from werofi_cg.measurements.dataset import Dataset, load_dataset
from werofi_cg.measurements.synth import make_dataset, paper_preset
from werofi_cg.model.compiled import CompiledModel
from werofi_cg.model.simulation import marker_track

#: The issue's ground truth (c_f0 = 0.1, unlike the bundled demo's 0.02).
TRUTH = {"c_m": 0.2, "c_f0": 0.1, "c_f12": 0.5, "c_f3": 0.6, "c_d0": 2.0, "c_d12": 6.0, "c_d3": 1.0, "K_s": 1.5}
DATA = {"duration_s": 30.0, "step_s": 1 / 300, "rate_hz": 50.0, "noise_m": 0.001, "seed": 0}
AGREE_TOL = 1e-9
#: least_squares projected to take longer than this gets its max_nfev capped.
BASELINE_BUDGET_S = 300.0
LSQ = {"method": "trf", "jac": "2-point", "x_scale": "start values"}
#: Targets from the issue, printed for context (never asserted).
TARGETS = {"identify_s": 5.0, "identify_speedup_vs_baseline": 4.0, "ipopt_speedup_vs_recorded": 5.0}
#: Ipopt on the nine runs before the compiled sensitivities (README, issue 12): too slow to re-run each time.
IPOPT_RECORDED_S = 395.0


def make_data(folder: Path) -> Dataset:
    """The nine identify runs of paper_preset() at TRUTH, written into ``folder`` and read back."""
    runs = [s for s in paper_preset() if s.role == "identify"]
    out = make_dataset(
        folder / "nine",
        runs,
        TRUTH,
        noise=DATA["noise_m"],
        seed=DATA["seed"],
        rate=DATA["rate_hz"],
        duration=DATA["duration_s"],
        step=DATA["step_s"],
        name="bench-nine",
    )
    return load_dataset(out)


class NumpyResiduals:
    """v_meas - v_sim of every experiment from simulate_steps (one C call each), as fit.py builds it in CasADi."""

    def __init__(self, model: CompiledModel, setups: list[Setup], names: list[str]) -> None:
        self.model, self.setups = model, setups
        self.idx = [model.index(n) for n in names]
        w = np.concatenate([s.weights for s in setups])
        self.w, self.total_t = w, float(w.sum())
        self.sqrt_w = np.sqrt(w / self.total_t)
        self.calls, self.seconds = 0, 0.0

    def speed(self, s: Setup, lam: np.ndarray) -> np.ndarray:
        p = s.p.copy()
        p[self.idx] = lam
        traj, _ = self.model.simulate_steps(s.x0, p, s.step, s.n_steps)  # a failed step leaves NaN: r is NaN
        at = s.sample @ np.vstack([s.x0, traj])  # states at the sample times
        pos, speed = marker_track(self.model, at, p)
        if s.velocity is None:
            return speed
        vx, vy = s.velocity @ pos[:, 0], s.velocity @ pos[:, 1]
        return np.sqrt(vx**2 + vy**2 + SPEED_EPS**2)

    def __call__(self, lam: np.ndarray) -> np.ndarray:
        return np.concatenate([s.v_meas - self.speed(s, lam) for s in self.setups])

    def threaded(self, lam: np.ndarray, pool: ThreadPoolExecutor) -> np.ndarray:
        """The same vector with the experiments spread over ``pool`` (simulate_steps releases the GIL)."""
        return np.concatenate(list(pool.map(lambda s: s.v_meas - self.speed(s, lam), self.setups)))

    def weighted(self, lam: np.ndarray) -> np.ndarray:
        """sqrt(w / T) r: its squared norm is the lsq objective sum w r^2 / T. Counts calls and time."""
        start = time.perf_counter()
        out = self.sqrt_w * self(lam)
        self.seconds += time.perf_counter() - start
        self.calls += 1
        return out

    def objectives(self, lam: np.ndarray) -> dict[str, float]:
        r = self(np.asarray(lam, dtype=float))
        return {
            "l1": float(np.dot(self.w, np.abs(r)) / self.total_t),
            "lsq": float(np.dot(self.w, r**2) / self.total_t),
        }


def _source_hash() -> str:
    """sha256 of the fit.py that was timed (it changes under the bench while the identification is developed)."""
    return hashlib.sha256(Path(inspect.getfile(Identification)).read_bytes()).hexdigest()


def _load() -> float | None:
    """1-minute load average: other processes on the machine inflate single-run timings."""
    return os.getloadavg()[0] if hasattr(os, "getloadavg") else None


def check_agreement(prob: Problem, resid: NumpyResiduals, points: dict[str, np.ndarray]) -> dict[str, object]:
    """Max |r_numpy - r_casadi| at each point (lambda by name); raises above AGREE_TOL."""
    scale = prob.scale
    diffs = {}
    for label, lam in points.items():
        r_ca = np.asarray(prob.residuals(lam / scale)).ravel()
        diffs[label] = float(np.max(np.abs(resid(lam) - r_ca)))
    worst = max(diffs.values())
    if not worst <= AGREE_TOL:
        raise SystemExit(
            f"bench: the NumPy residual of the least_squares baseline disagrees with the CasADi "
            f"residuals (max |difference| {worst:.3g} > {AGREE_TOL:g} m/s); not timing it: {diffs}"
        )
    return {"tolerance_m_per_s": AGREE_TOL, "max_abs_diff": worst, "points": diffs, "samples": prob.n_res}


def _errors(params: dict[str, float]) -> dict[str, float]:
    """Relative error [%] of each fitted parameter against TRUTH."""
    return {n: 100.0 * (params[n] - TRUTH[n]) / TRUTH[n] for n in params}


def fit_steps(
    model: CompiledModel, dataset: Dataset, ident: Identification, info: dict[str, Bounds]
) -> dict[str, float]:
    """Each experiment's RK4 step as ``ident`` picks it (runs.tolerance_step at the start values): the same step rule
    for the baseline, the evaluation costs and the fits."""
    start = {n: b.start for n, b in info.items()}
    return {e.name: ident.step or tolerance_step(model, e, start, ident.step_tol) for e in dataset.identify}


def baseline_fit(
    model: CompiledModel,
    dataset: Dataset,
    names: list[str],
    info: dict[str, Bounds],
    per_eval_s: float,
    steps: dict[str, float],
) -> dict[str, object]:
    """least_squares on the NumPy residual; max_nfev capped when the projection exceeds the budget."""
    n = len(names)
    start_vals = np.array([info[k].start for k in names])
    lo, hi = np.array([info[k].lower for k in names]), np.array([info[k].upper for k in names])
    default_nfev = 100 * n  # least_squares' own default for trf
    # Worst case per counted evaluation: itself plus a fresh 2-point Jacobian (n more).
    affordable = max(1, math.floor(BASELINE_BUDGET_S / ((n + 1) * per_eval_s)))
    max_nfev = min(default_nfev, affordable)
    t0 = time.perf_counter()
    setups = [setup(model, e, steps[e.name], {}) for e in dataset.identify]
    resid = NumpyResiduals(model, setups, names)
    sol = least_squares(
        resid.weighted, start_vals, jac="2-point", bounds=(lo, hi), method="trf", x_scale=start_vals, max_nfev=max_nfev
    )
    wall = time.perf_counter() - t0
    capped = max_nfev < default_nfev and sol.status == 0
    params = {k: float(v) for k, v in zip(names, sol.x)}
    out: dict[str, object] = {
        "settings": LSQ
        | {
            "ftol": 1e-8,
            "xtol": 1e-8,
            "gtol": 1e-8,
            "max_nfev": max_nfev,
            "default_max_nfev": default_nfev,
            "threads": 1,
        },
        "wall_s": wall,
        "status": int(sol.status),
        "success": bool(sol.success),
        "message": sol.message,
        "nfev": int(sol.nfev),
        "njev": int(sol.njev),
        "residual_calls": resid.calls,
        "residual_seconds": resid.seconds,
        "per_residual_s": resid.seconds / max(resid.calls, 1),
        "objective_lsq": float(2 * sol.cost),
        "params": params,
        "errors_percent": _errors(params),
        "active_bounds": [k for k, a in zip(names, sol.active_mask) if a != 0],
        "capped": capped,
    }
    if capped:
        out["extrapolated_s"] = wall * default_nfev / max(sol.nfev, 1)
        out["extrapolation"] = f"wall time x default max_nfev {default_nfev} / nfev {sol.nfev} (capped run)"
    return out


def werofi_fit(dataset: Dataset, objective: str, solver: str = "trust-region", route: str = "compiled") -> dict:
    """Identification(objective=..., solver=...).fit(dataset) by ``route``, timed; a failure is recorded, not raised."""
    fit = Identification(verbose=False, objective=objective, solver=solver)
    saved, problem_module.ROUTE = problem_module.ROUTE, route
    start = time.perf_counter()
    try:
        with identify_costs.model_steps() as steps:
            fit.fit(dataset)
    except Exception as exc:  # a failed fit is a result of the bench, not a crash of it
        return {
            "objective": objective,
            "wall_s": time.perf_counter() - start,
            "error": " ".join(f"{type(exc).__name__}: {exc}".split()),
        }
    finally:
        problem_module.ROUTE = saved
    wall = time.perf_counter() - start
    ev = fit.problem_.evaluator
    return {
        "route": fit.problem_.route,
        "evaluations": None if ev is None else {"counts": dict(ev.counts), "seconds": dict(ev.seconds)},
        "model_steps": steps,
        "objective": objective,
        "wall_s": wall,
        "solve_s": fit.solve_seconds_,
        "iterations": fit.iterations_,
        "status": fit.status_,
        "objective_value": fit.objective_value_,
        "error_percent": fit.error_percent_,
        "params": dict(fit.params_),
        "errors_percent": _errors(fit.params_),
    }


def run(model: CompiledModel) -> dict[str, object]:
    """The data, the agreement check, the per-evaluation costs, then the three fits."""
    load, source = {"start": _load()}, _source_hash()
    ident = Identification(verbose=False)
    names = ident.free
    info = free_bounds(model, names, {}, {}, {})
    start_vals = np.array([info[k].start for k in names])
    truth = np.array([TRUTH[k] for k in names])
    with tempfile.TemporaryDirectory(prefix="werofi_bench_identify_") as tmp:
        t0 = time.perf_counter()
        dataset = make_data(Path(tmp))
        synth_s = time.perf_counter() - t0
    steps = fit_steps(model, dataset, ident, info)
    setups = [setup(model, e, steps[e.name], {}) for e in dataset.identify]
    prob = ident.build(model, setups)
    resid = NumpyResiduals(model, setups, names)
    agreement = check_agreement(prob, resid, {"start (Table III)": start_vals, "truth": truth})

    bounds = [np.array([getattr(info[k], a) for k in names]) for a in ("lower", "upper", "start")]
    prob_ca = build_problem(model, setups, names, prob.scale, *bounds, "l1", route="casadi")
    agreement["casadi_route"] = check_agreement(prob_ca, resid, {"start (Table III)": start_vals})

    print("bench: identify: residual and Jacobian evaluations (compiled, CasADi, NumPy) ...", flush=True)
    theta0 = start_vals / prob.scale
    np_res = measure(lambda: resid(start_vals), repeats=3)
    with ThreadPoolExecutor(2) as pool:
        np_res2 = measure(lambda: resid.threaded(start_vals, pool), repeats=3)
    costs = identify_costs.measure(prob, prob_ca, theta0)
    theta = ca.MX.sym("theta", len(names))
    jac_fn = ca.Function("jac_residuals", [theta], [ca.jacobian(prob.residuals(theta), theta)])
    # What Ipopt's graph gets: the same compiled Jacobian through the residuals' Callback.
    prob.evaluator.forget()
    cb_jac = measure(lambda: (prob.evaluator.forget(), jac_fn(theta0)), repeats=2)
    fd_jac_s = (len(names) + 1) * np_res.median  # 2-point: f(x) and one step per parameter

    print(f"bench: identify: least_squares baseline (trf, 2-point; budget {BASELINE_BUDGET_S:.0f} s) ...", flush=True)
    base = baseline_fit(model, dataset, names, info, np_res.median, steps)
    load["after least_squares"] = _load()
    fits = {}
    for key, objective, solver, route in (
        ("l1", "l1", "trust-region", "compiled"),
        ("lsq", "lsq", "trust-region", "compiled"),
        ("l1-ipopt", "l1", "ipopt", "compiled"),
        ("l1-casadi", "l1", "trust-region", "casadi"),
    ):
        print(f"bench: identify: Identification(objective={objective!r}, solver={solver!r}).fit, {route} ...")
        fits[key] = werofi_fit(dataset, objective, solver, route)
        load[f"after {key}"] = _load()

    objectives = {
        "start": resid.objectives(start_vals),
        "truth": resid.objectives(truth),
        "least_squares": resid.objectives(np.array([base["params"][k] for k in names])),
    }
    for objective, f in fits.items():
        if "params" in f:
            objectives[f"fit_{objective}"] = resid.objectives(np.array([f["params"][k] for k in names]))
    base_s = float(base.get("extrapolated_s", base["wall_s"]))
    for f in fits.values():
        if "error" not in f:
            f["speedup_vs_baseline"] = base_s / f["wall_s"]
            f["solve_speedup_vs_baseline"] = base_s / f["solve_s"]
    return {
        "data": DATA
        | {
            "experiments": [e.name for e in dataset.identify],
            "samples": int(prob.n_res),
            "rk4_steps_per_experiment": [s.n_steps for s in setups],
            "fit_step_s": steps,
            "synth_s": synth_s,
        },
        "truth": TRUTH,
        "start": dict(zip(names, start_vals.tolist())),
        "bounds": {k: [info[k].lower, info[k].upper] for k in names},
        "targets": TARGETS,
        "agreement": agreement,
        "evaluation": costs
        | {
            "numpy_residuals_s": np_res.median,
            "numpy_residuals_2threads_s": np_res2.median,
            "callback_jacobian_s": cb_jac.median,
            "fd_jacobian_2point_s": fd_jac_s,
            "numpy_samples_s": {"numpy_residuals": np_res.seconds, "numpy_residuals_2threads": np_res2.seconds},
        },
        "least_squares": base,
        "fits": fits,
        "objectives_at": objectives,
        "fit_py_sha256": source,
        "load_average_1min": load,
        "cpus": len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else None,
    }


def _fit_row(label: str, f: dict, ref: str, base_s: float, target: str) -> Row:
    if "error" in f:
        return (label, "failed", "", ref, "", "(see notes)")
    return row(label, f["wall_s"], None, ref, base_s / f["wall_s"], target)


def _speedup_target(base_s: float, f: dict) -> str:
    want = TARGETS["identify_speedup_vs_baseline"]
    return "" if "error" in f else f">= {want:g}x: {yes(base_s / f['wall_s'] >= want)}"


def rows(res: dict) -> list[Row]:
    base, fits, ev = res["least_squares"], res["fits"], res["evaluation"]
    base_s = float(base.get("extrapolated_s", base["wall_s"]))
    tag = " (extrapolated)" if base["capped"] else ""
    ref = f"least_squares trf 2-point {fmt_time(base_s)}{tag}"
    l1, lsq, ip, old = fits["l1"], fits["lsq"], fits["l1-ipopt"], fits["l1-casadi"]
    out = [_fit_row("9-experiment fit, l1 (Eq. 22): fit()", l1, ref, base_s, _speedup_target(base_s, l1))]
    if "error" not in l1:
        goal = TARGETS["identify_s"]
        out += [
            row("  of which the solver (solve_seconds_)", l1["solve_s"], None, ref, base_s / l1["solve_s"]),
            row(
                "  9-experiment fit vs target",
                l1["wall_s"],
                None,
                f"target {goal:g} s",
                goal / l1["wall_s"],
                f"<= {goal:g} s: {yes(l1['wall_s'] <= goal)}",
            ),
        ]
        if "error" not in old:
            label = "  l1 fit() against the CasADi-AD route"
            out.append(
                row(
                    label, l1["wall_s"], None, f"route='casadi' {fmt_time(old['wall_s'])}", old["wall_s"] / l1["wall_s"]
                )
            )
    out.append(_fit_row("9-experiment fit, lsq (same objective)", lsq, ref, base_s, _speedup_target(base_s, lsq)))
    if "error" not in lsq:
        out.append(row("  of which the solver (solve_seconds_)", lsq["solve_s"], None, ref, base_s / lsq["solve_s"]))
    want = TARGETS["ipopt_speedup_vs_recorded"]
    ip_target = "" if "error" in ip else f">= {want:g}x: {yes(IPOPT_RECORDED_S / ip['wall_s'] >= want)}"
    out.append(
        _fit_row(
            "9-experiment fit, l1 by Ipopt (whole NLP)",
            ip,
            f"recorded {IPOPT_RECORDED_S:g} s",
            IPOPT_RECORDED_S,
            ip_target,
        )
    )
    if "error" not in ip and "error" not in l1:
        ref_ip = f"solver='ipopt' {fmt_time(ip['wall_s'])}"
        out.append(
            row("  l1 fit() against Ipopt on the whole NLP", l1["wall_s"], None, ref_ip, ip["wall_s"] / l1["wall_s"])
        )
    out.append(
        row(
            "  residual r(theta): NumPy + simulate_steps, serial",
            ev["numpy_residuals_s"],
            None,
            f"compiled route, 2 threads {fmt_time(ev['compiled_residuals_s'])}",
            ev["compiled_residuals_s"] / ev["numpy_residuals_s"],
        )
    )
    return out + identify_costs.rows(ev, ev["fd_jacobian_2point_s"], len(res["start"]))


def param_table(res: dict) -> str:
    """Truth, start and each fit's value and relative error per parameter."""
    fits = [("least_squares", res["least_squares"])]
    fits += [(f"fit {k}", f) for k, f in res["fits"].items() if "params" in f]
    head = ("parameter", "truth", "start", *(c for name, _ in fits for c in (name, "error")))
    body = []
    for k, t in res["truth"].items():
        cells = [k, f"{t:g}", f"{res['start'][k]:g}"]
        for _, f in fits:
            cells += [f"{f['params'][k]:.4g}", f"{f['errors_percent'][k]:+.1f}%"]
        body.append(tuple(cells))
    worst = ["max |error|", "", ""]
    for _, f in fits:
        worst += ["", f"{max(abs(e) for e in f['errors_percent'].values()):.1f}%"]
    body.append(tuple(worst))
    return table(body, head, right=tuple(range(1, len(head))))


def notes(res: dict) -> list[str]:
    base, fits, ev, ag, data = (res["least_squares"], res["fits"], res["evaluation"], res["agreement"], res["data"])
    obj = res["objectives_at"]
    out = [
        f"Identification data: {len(data['experiments'])} identify runs of paper_preset() ({data['duration_s']:g} s "
        f"each, RK4 h = 1/{round(1 / data['step_s'])} s, {data['rate_hz']:g} Hz, {data['noise_m'] * 1e3:g} mm "
        f"noise, seed {data['seed']}), {data['samples']} speed samples; start = Table III, bounds MODEL.md Sec. 4.",
        "  Fits, baseline and evaluation costs at the same steps, each experiment's as Identification picks it "
        f"(runs.tolerance_step): h = {', '.join(sorted({f'1/{1 / h:.0f}' for h in data['fit_step_s'].values()}))} s; "
        f"{', '.join(str(n) for n in data['rk4_steps_per_experiment'])} RK4 steps.",
        f"Agreement (checked before timing): NumPy residual (simulate_steps + marker_track + velocity_operator) vs "
        f"the CasADi residuals Function, max |difference| {ag['max_abs_diff']:.2g} m/s at start and truth "
        f"(tol {AGREE_TOL:g}).",
        f"Baseline: least_squares(method='trf', jac='2-point', x_scale=start, bounds), serial: status "
        f"{base['status']} ({base['message']}), nfev {base['nfev']}, njev {base['njev']}, "
        f"{base['residual_calls']} residual evaluations at {fmt_time(base['per_residual_s'])} each.",
    ]
    if base["capped"]:
        out.append(
            f"  CAPPED at max_nfev {base['settings']['max_nfev']} (projected past {BASELINE_BUDGET_S:.0f} s): "
            f"ran {fmt_time(base['wall_s'])}; the ratios use {fmt_time(base['extrapolated_s'])}, extrapolated "
            f"as {base['extrapolation']}."
        )
    for name, f in fits.items():
        if "error" in f:
            out.append(f"fit {name}: FAILED after {fmt_time(f['wall_s'])}: {f['error']}")
        else:
            out.append(
                f"fit {name} ({f['route']} route): {f['status']}, {f['iterations']} iterations "
                f"({fmt_time(f['solve_s'] / max(f['iterations'], 1))} each), objective "
                f"{f['objective_value']:.6g}, error_percent_ {f['error_percent']:.3g}%; fit() "
                f"{fmt_time(f['wall_s'])}, solver {fmt_time(f['solve_s'])}."
            )
            if f.get("evaluations"):
                n, t = f["evaluations"]["counts"], f["evaluations"]["seconds"]
                steps = f["model_steps"]
                rest = f["wall_s"] - t["residuals"] - t["jacobians"] - steps["seconds"]
                kind = "LPs" if f["objective"] == "l1" else "BVLS solves"
                solved = f"{steps['calls']} {kind} {fmt_time(steps['seconds'])}; " if steps["calls"] else ""
                out.append(
                    f"  evaluations: {n['jacobians']} Jacobians ({fmt_time(t['jacobians'])}), {n['residuals']} "
                    f"residuals ({fmt_time(t['residuals'])}); {solved}everything else (solver, set-up, "
                    f"intervals) {fmt_time(rest)}."
                )
    out.append(
        "Objectives at each point (l1 = sum w|r|/T, lsq = sum w r^2/T): "
        + "; ".join(f"{k} {v['l1']:.6g} / {v['lsq']:.6g}" for k, v in obj.items())
        + "."
    )
    below = []
    for name, key, metric in [
        ("least_squares", "least_squares", "lsq"),
        *((f"fit {k}", f"fit_{k}", k.split("-")[0]) for k in fits if f"fit_{k}" in obj),
    ]:
        rel = obj[key][metric] / obj["truth"][metric] - 1
        below.append(f"{name} {100 * rel:+.2f}% ({metric})")
    out.append(
        "  objective at each fit relative to the truth's, in the fit's own metric: "
        + ", ".join(below)
        + " (<= 0: the fit explains the noisy data as well as the truth does; parameter errors are then the "
        "data's, not the solver's)."
    )
    out.append(
        f"Per evaluation: NumPy residual on 2 threads {fmt_time(ev['numpy_residuals_2threads_s'])} "
        f"(the baseline above runs serially); the compiled Jacobian through the residuals' CasADi Callback "
        f"(what Ipopt's graph calls) {fmt_time(ev['callback_jacobian_s'])}."
    )
    out += identify_costs.notes(ev)
    loads = ", ".join(f"{k} {v:.2f}" for k, v in res["load_average_1min"].items() if v is not None)
    out.append(
        f"Each fit is timed once (no minimum column). 1-min load average on {res['cpus']} CPUs: {loads}; "
        "the bench itself adds up to 1 (serial baseline) or 2 (the fits' mapped simulations),"
    )
    out.append("  so a higher load means other processes shared the machine and the single-run times are inflated.")
    ratios = [f"{k} {fmt_ratio(f['speedup_vs_baseline'])}" for k, f in fits.items() if "error" not in f]
    out.append(
        f"Targets (issue 12): the nine-experiment fit in <= {TARGETS['identify_s']:g} s on this 2-core machine and "
        f">= {TARGETS['identify_speedup_vs_baseline']:g}x faster than the least_squares baseline; measured "
        f"baseline / fit(): {', '.join(ratios) or 'n/a'}. Ipopt >= {TARGETS['ipopt_speedup_vs_recorded']:g}x "
        f"faster than the {IPOPT_RECORDED_S:g} s recorded before the compiled sensitivities (not re-measured)."
    )
    return out
