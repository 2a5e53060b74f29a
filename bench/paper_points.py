"""``python -m bench.paper_points``: the paper's measured points against the model, three measurements.

1. ``fits``: what reconciles the model with the paper's four measured points (data/paper/).
   Table III's hydrodynamics held (the data set's ``[fixed]``), the wire gain (k1 = k2 = k)
   and the servo roll-off (``servo_bandwidth``, tau_s) freed in turn, each fit minimising the
   table error (the mean of |U - U_model| / U, docs/data.md) over those one or two
   parameters. The settled speeds and their exact derivatives come from
   ``werofi_cg.model.settled`` (the sweep's settle rule, windows fixed at the fit's start);
   the L1 objective is minimised in its smooth epigraph form (min mean t_i subject to
   -t_i <= e_i <= t_i) by SLSQP with those derivatives, from the best point of a coarse grid
   (the roll-off's slope vanishes at tau_s = 0, so a fit started there would never leave it).
   Then leave-one-out: each point predicted by the fit to the other three. A measurement for
   the later steady-table fit and diagnosis, not the tool's own answer.
2. ``cost``: the settled speed's cost per gait, next to one plain compiled RK4 swim of the
   same length (the ratio is what matters; the machine is shared).
3. ``integrators``: docs/model.md's reference table with explicit Euler at the paper's step
   (mean over 20-40 s), beside 1/600 s, 1/1200 s, semi-implicit Euler and RK4.

``--only fits|cost|integrators`` runs one part; ``--grid N`` sets the grid's k points (default 24).
"""

from __future__ import annotations

import argparse
import itertools
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.optimize import minimize

from werofi_cg.measurements.dataset import load_dataset
from werofi_cg.measurements.steady_error import leave_one_out, noise_floor, row_errors, table_error
from werofi_cg.model.compiled import CompiledModel, compiled
from werofi_cg.model.fixed_step import simulate_fixed_step
from werofi_cg.model.settled import Window, find_window, settled_speed
from werofi_cg.model.simulation import experiment_params, initial_state

PAPER = Path(__file__).resolve().parents[1] / "data" / "paper"
BOUNDS = {"k": (0.2, 2.5), "tau_s": (0.0, 0.2)}  # the assumption's and the effect's bounds (docs/model.md)
SCALE = {"k": 1.0, "tau_s": 0.1}  # the optimiser's variables are value / scale, O(1)
DIRECTION = {"k": {"k1": 1.0, "k2": 1.0}, "tau_s": "tau_s"}
CASES = {"nothing": (), "the wire gain": ("k",), "the roll-off": ("tau_s",), "both": ("k", "tau_s")}
START = {"k": 0.67, "tau_s": 0.0}  # the assumed gain, the effect off


def overrides(names: Sequence[str], theta: Sequence[float]) -> dict[str, float]:
    """Model parameters for the freed values: k sets k1 = k2."""
    out: dict[str, float] = {}
    for name, value in zip(names, theta):
        out.update({"k1": value, "k2": value} if name == "k" else {name: value})
    return out


@dataclass
class Points:
    """The model's settled speeds at the table's gaits, with fixed windows, and their derivatives."""

    model: CompiledModel
    gaits: list[tuple[float, float, float]]
    base: dict[str, float]
    windows: list[Window] | None = None

    def params(self, gait: tuple[float, float, float], extra: dict[str, float]) -> np.ndarray:
        return experiment_params(self.model, *gait, **{**self.base, **extra})

    def fix_windows(self, names: Sequence[str], theta: Sequence[float]) -> None:
        self.windows = [find_window(self.model, self.params(g, overrides(names, theta))) for g in self.gaits]

    def speeds(self, names: Sequence[str], theta: Sequence[float], rows: Sequence[int], grad: bool = False) -> tuple:
        """(M (len(rows),), dM (len(rows), len(names)) or None, all windows still settled)."""
        extra = overrides(names, theta)
        out = [
            settled_speed(
                self.model,
                self.params(self.gaits[i], extra),
                self.windows[i],
                [DIRECTION[n] for n in names] if grad else (),
            )
            for i in rows
        ]
        m = np.array([s.U for s in out])
        dm = np.array([s.dU for s in out]) if grad and names else None
        return m, dm, all(s.settled for s in out)


def l1_fit(points: Points, names: Sequence[str], measured: np.ndarray, rows: Sequence[int], start: np.ndarray):
    """theta minimising the mean |e_i| over ``rows`` (epigraph form, SLSQP with exact gradients)."""
    m_n, u = len(names), measured[list(rows)]
    scale = np.array([SCALE[n] for n in names])
    cache: dict[bytes, tuple] = {}

    def at(z: np.ndarray) -> tuple:
        key = z[:m_n].tobytes()
        if key not in cache:
            m, dm, _ = points.speeds(names, z[:m_n] * scale, rows, grad=True)
            cache[key] = (100 * (m - u) / u, 100 * dm * scale / u[:, None])
        return cache[key]

    def constraints(z: np.ndarray) -> np.ndarray:
        e, _ = at(z)
        return np.concatenate([z[m_n:] - e, z[m_n:] + e])

    def jacobian(z: np.ndarray) -> np.ndarray:
        _, de = at(z)
        eye = np.eye(len(rows))
        return np.vstack([np.hstack([-de, eye]), np.hstack([de, eye])])

    e0, _ = at(start / scale)
    z0 = np.concatenate([start / scale, np.abs(e0) + 1e-3])
    bounds = [(BOUNDS[n][0] / SCALE[n], BOUNDS[n][1] / SCALE[n]) for n in names] + [(0, None)] * len(rows)
    cost = np.concatenate([np.zeros(m_n), np.full(len(rows), 1 / len(rows))])
    res = minimize(
        lambda z: cost @ z,
        z0,
        jac=lambda z: cost,
        bounds=bounds,
        constraints=[{"type": "ineq", "fun": constraints, "jac": jacobian}],
        method="SLSQP",
        options={"maxiter": 200, "ftol": 1e-10},
    )
    return res.x[:m_n] * scale, len(cache)


def grid(names: Sequence[str], n_k: int) -> list[np.ndarray]:
    axes = {"k": np.linspace(0.5, 2.3, n_k), "tau_s": np.linspace(0.0, 0.12, 13)}
    return [np.array(v) for v in itertools.product(*(axes[n] for n in names))]


def fit_case(points: Points, names: Sequence[str], measured: np.ndarray, n_k: int) -> dict:
    """The fit to all rows and the leave-one-out predictions for one set of freed parameters."""
    n = len(measured)
    start = np.array([START[k] for k in names])
    points.fix_windows(names, start)
    if not names:
        m, _, settled = points.speeds(names, [], range(n))
        return {"theta": start, "M": m, "loo": leave_one_out(measured, lambda kept, i: m[i]), "settled": settled}
    # The grid once for every subset: each row's speed at every grid point.
    candidates = grid(names, n_k)
    at_grid = np.array([points.speeds(names, c, range(n))[0] for c in candidates])

    def fit(rows: Sequence[int]) -> np.ndarray:
        rel = np.abs(at_grid[:, rows] - measured[rows]) / measured[rows]
        best = candidates[int(np.argmin(rel.mean(axis=1)))]
        return l1_fit(points, names, measured, rows, best)[0]

    theta = fit(list(range(n)))
    m, _, settled = points.speeds(names, theta, range(n))
    if not settled:  # the windows chosen at the start no longer hold the settled cycle: choose again
        points.fix_windows(names, theta)
        theta = fit(list(range(n)))
        m, _, settled = points.speeds(names, theta, range(n))

    def predict(kept: tuple[int, ...], i: int) -> float:
        return float(points.speeds(names, fit(list(kept)), [i])[0][0])

    return {"theta": theta, "M": m, "loo": leave_one_out(measured, predict), "settled": settled}


def fits(model: CompiledModel, n_k: int) -> None:
    data = load_dataset(PAPER, require_identify=False)
    rows = data.steady_rows
    measured = np.array([r.speed_mps for r in rows])
    gaits = [r.gait for r in rows]
    table = data.steady[0]
    base = {**data.fixed.as_dict(), "marker_x": table.marker[0], "marker_y": table.marker[1]}
    points = Points(model, gaits, base)
    length = model.body_length
    i1 = gaits.index((1.0, 0.09, 0.0))
    i5 = gaits.index((5.0, 0.09, 0.0))
    print(f"data/paper: {len(rows)} points; noise floor {noise_floor(measured, [r.speed_sd_mps for r in rows]):.2f}%")
    print(
        "rows: " + ", ".join(f"{f:g} Hz {100 * a:g} cm b {b:g}: {u:.4f} m/s" for (f, a, b), u in zip(gaits, measured))
    )
    print(f"measured Sw at 9 cm, 1 -> 5 Hz: {measured[i1] / length:.3f} -> {measured[i5] / (5 * length):.3f}\n")
    print("| freed | values | errors (rows in order) | mean | leave-one-out | Sw 1 -> 5 Hz | settled | s |")
    print("|---|---|---|---|---|---|---|---|")
    for label, names in CASES.items():
        start = time.perf_counter()
        out = fit_case(points, names, measured, n_k)
        theta = dict(zip(names, out["theta"]))
        values = ", ".join(f"{n} = {v:.4g}" for n, v in theta.items()) or "k = 0.67, tau_s = 0"
        errors = ", ".join(f"{e:+.1f}" for e in row_errors(measured, out["M"]))
        sw = f"{out['M'][i1] / length:.3f} -> {out['M'][i5] / (5 * length):.3f}"
        print(
            f"| {label} | {values} | {errors}% | {table_error(measured, out['M']):.1f}% | "
            f"{out['loo'].error:.1f}% | {sw} | {out['settled']} | {time.perf_counter() - start:.0f} |"
        )
        if names:
            print(f"|   (leave-one-out predictions {', '.join(f'{e:+.1f}' for e in out['loo'].errors)}%) |||||||")


def cost(model: CompiledModel, repeats: int = 5) -> None:
    """Seconds per gait of the settled speed's parts, against one compiled RK4 swim as long as the window's end."""
    print("| gait | window end [s] | RK4 swim | find_window | U at a fixed window | + 2 directions | + 8 directions |")
    print("|---|---|---|---|---|---|---|")
    eight = ["k1", "k2", "tau_s", "c_d0", "K_s", "c_m", "marker_x", "c_d3"]
    for gait in ((1.0, 0.09, 0.0), (2.0, 0.085, 0.47), (5.0, 0.09, 0.0)):
        p = experiment_params(model, *gait, k1=1.4, k2=1.4, tau_s=0.04)
        window = find_window(model, p)
        x0 = initial_state(model, p)

        def best(fn) -> float:
            times = []
            for _ in range(repeats):
                t0 = time.perf_counter()
                fn()
                times.append(time.perf_counter() - t0)
            return min(times)

        base = best(lambda x0=x0, p=p, w=window: model.simulate_steps(x0, p, w.step, w.n_steps))
        parts = [
            best(lambda p=p: find_window(model, p)),
            best(lambda p=p, w=window: settled_speed(model, p, w)),
            best(lambda p=p, w=window: settled_speed(model, p, w, ["k1", "tau_s"])),
            best(lambda p=p, w=window: settled_speed(model, p, w, eight)),
        ]
        shown = " | ".join(f"{1e3 * t:.1f} ms ({t / base:.1f}x)" for t in parts)
        print(f"| {gait} | {window.end:g} | {1e3 * base:.1f} ms | {shown} |")


def integrators(model: CompiledModel) -> None:
    gaits = [(2.0, 0.085, 0.47), (1.0, 0.09, 0.0), (4.0, 0.09, 0.0), (5.0, 0.09, 0.0)]
    length = model.body_length
    print("| integrator, step | turn U | U at 9 cm, 1 / 4 / 5 Hz | Sw at 9 cm, 1 -> 5 Hz | max abs(Phi - beta_2/2) |")
    print("|---|---|---|---|---|")
    for integrator, n in (("euler", 300), ("euler", 600), ("euler", 1200), ("semi-implicit", 300), ("rk4", 300)):
        swims = [simulate_fixed_step(*g, duration=40.0, step=1 / n, integrator=integrator, model=model) for g in gaits]
        u = [s.mean_speed(20.0, 40.0) for s in swims]
        fin = [s.fin_excursion(20.0, 40.0) for s in swims]
        print(
            f"| {integrator}, 1/{n} s | {u[0]:.3f} | {u[1]:.3f} / {u[2]:.3f} / {u[3]:.3f} | "
            f"{u[1] / length:.3f} -> {u[3] / (5 * length):.3f} | {' / '.join(f'{v:.3f}' for v in fin)} |"
        )


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--only", choices=("fits", "cost", "integrators"))
    parser.add_argument("--grid", type=int, default=24, help="grid points in k for the fits' start")
    args = parser.parse_args(argv)
    model = compiled()
    if args.only in (None, "integrators"):
        integrators(model)
        print()
    if args.only in (None, "cost"):
        cost(model)
        print()
    if args.only in (None, "fits"):
        fits(model, args.grid)
    return 0


if __name__ == "__main__":
    sys.exit(main())
