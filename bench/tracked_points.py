"""``python -m bench.tracked_points``: how much a tracked tail tip narrows the wire gain's interval (predicted).

A synthetic set: the paper's nine straight identification runs (f = 1, 1.25, ..., 3 Hz,
a = 8.5 cm, 20 s at 50 Hz) of a fish whose wire gain is k = 1.2 (k1 = k2), the hydrodynamics
of the tests' truth, 1 mm camera noise on the marker (the head CM) and 2 mm on a tracked tail
tip (``synth --point tail_tip=3:0.1355,0 --point-noise 0.002``). Free: the eight Table III
parameters and the wire gain as one direction (k1 = k2 = k).

The prediction is linear, at the truth, from the exact sensitivities (``simulate_sens`` with
S0, ``marker_sens``, ``model.points.point_sensitivities``), with the noise levels estimated
from the set (4th differences, identify/runs.py's ``position_noise``):

- speed term: r_v = v_e - |D p_s| at the samples (D the speed estimator); J_v = (v_x D dp_x +
  v_y D dp_y) / v; weight 1 / s_j^2, s_j = sigma_m |row j of D| (the speed noise identify uses);
- point term: r_p = (tip - marker)_e - (tip - marker)_s per sample and axis, world frame;
  J_p = d(tip - marker) / dtheta; weight 1 / sigma_rel^2, sigma_rel estimated from the
  measured relative track (it holds both the tip's and the marker's noise);
- covariance: the sandwich H^-1 B H^-1 of that weighted least squares, with H = J^T W J and
  B = J^T W Sigma W J for the noise's true covariance Sigma: the speed noise is correlated
  over the estimator's window (sigma_m^2 U D D^T U), and the marker's noise enters both terms
  (their cross-covariance -sigma_m^2 U_x D, U_y D), so neither is taken as independent.

Printed: the noise estimates, the 95% half-width of k from the head alone and with the tip,
their ratio, and the same for every free parameter. ``--keep DIR`` keeps the set.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

import numpy as np

from werofi_cg.identify.runs import position_noise
from werofi_cg.measurements.dataset import Experiment, load_dataset
from werofi_cg.measurements.estimator import velocity_operator
from werofi_cg.measurements.point_measures import lateral_amplitude, travel_normal
from werofi_cg.measurements.points import parse_point_option
from werofi_cg.measurements.synth import Spec, make_dataset
from werofi_cg.model.compiled import CompiledModel, compiled
from werofi_cg.model.points import point_sensitivities, point_tracks
from werofi_cg.model.simulation import experiment_params, initial_state, simulate
from werofi_cg.model.start_sensitivity import start_sensitivity

TRUTH = {"c_m": 0.2, "c_f0": 0.1, "c_f12": 0.5, "c_f3": 0.6, "c_d0": 2.0, "c_d12": 6.0, "c_d3": 1.0, "K_s": 1.5}
GAIN = 1.2
DIRECTIONS = [*TRUTH, "wire_gain"]
STEP = 1 / 300
Z95 = 1.959963984540054
TIP = parse_point_option("tail_tip=3:0.1355,0")


def make_set(out: Path, marker_noise: float, tip_noise: float, duration: float) -> Path:
    runs = [
        Spec(f"f{1 + 0.25 * k:.2f}", 1 + 0.25 * k, heading=np.radians(40.0 * k), duration=duration) for k in range(9)
    ]
    params = {**TRUTH, "k1": GAIN, "k2": GAIN}
    return make_dataset(out, runs, params, noise=marker_noise, seed=1, points=(TIP,), point_noise=tip_noise)


def _dp(model: CompiledModel, names: list[str]) -> np.ndarray:
    dp = np.zeros((len(model.sens_parameters), model.sens_directions))
    for j, name in enumerate(names):
        for p in ("k1", "k2") if name == "wire_gain" else (name,):
            dp[model.sens_parameters.index(model.index(p)), j] = 1.0
    return dp


def jacobians(model: CompiledModel, e: Experiment) -> tuple[np.ndarray, ...]:
    """(velocity D-applied pieces, J_v (n, P), J_p (2n, P), D) of one run at the truth."""
    p = experiment_params(model, e.frequency_hz, e.amplitude_m, e.bias_rad, None, **TRUTH, k1=GAIN, k2=GAIN)
    x0 = initial_state(model, p, heading=e.heading0_rad, marker=(float(e.x[0]), float(e.y[0])))
    per = round(float(np.median(np.diff(e.t))) / STEP)
    n_steps = per * (e.t.size - 1)
    cols_m, cols_p, pos_m = [], [], None
    for block in (DIRECTIONS[:8], DIRECTIONS[8:]):
        dp = _dp(model, block)
        s0 = start_sensitivity(model, x0, p, dp, anchored=True)
        traj, sens, failed = model.simulate_sens(x0, p, dp, STEP, n_steps, with_start=True, s0=s0)
        assert not failed
        xs, ss = traj[::per], sens[::per]
        m = model.marker_sens(xs, ss, p, dp)
        tip, dtip = point_sensitivities(model, xs, ss, p, dp, [TIP])
        cols_m.append(m["dpos"][:, :, : len(block)])
        cols_p.append((dtip[:, 0] - m["dpos"])[:, :, : len(block)])
        pos_m = m["pos"]
    dpos, drel = np.concatenate(cols_m, axis=2), np.concatenate(cols_p, axis=2)
    d = velocity_operator(e.t)
    vx, vy = d @ pos_m[:, 0], d @ pos_m[:, 1]
    v = np.hypot(vx, vy)
    ux, uy = vx / v, vy / v
    jv = ux[:, None] * (d @ dpos[:, 0]) + uy[:, None] * (d @ dpos[:, 1])
    jp = np.concatenate([drel[:, 0], drel[:, 1]])
    return ux, uy, jv, jp, d


def predict(data, model: CompiledModel) -> dict[str, object]:
    """The head-only and with-tip covariances of the free parameters (module docstring)."""
    n_par = len(DIRECTIONS)
    sig_m = float(np.median([position_noise(e.t, e.x, e.y) for e in data.identify]))
    rel = [np.column_stack([e.points["tail_tip"][:, 0] - e.x, e.points["tail_tip"][:, 1] - e.y]) for e in data.identify]
    sig_rel = float(np.median([position_noise(e.t, r[:, 0], r[:, 1]) for e, r in zip(data.identify, rel)]))
    h_v, b_v, h_p, b_x = (np.zeros((n_par, n_par)) for _ in range(4))
    for e in data.identify:
        ux, uy, jv, jp, d = jacobians(model, e)
        s_v = sig_m * np.sqrt(np.asarray(d.multiply(d).sum(axis=1)).ravel())
        wv = jv / s_v[:, None] ** 2
        h_v += jv.T @ wv
        # B = (W J)^T Sigma (W J): Sigma_v = sigma_m^2 sum_a U_a D D^T U_a.
        for u in (ux, uy):
            g = d.T @ (u[:, None] * wv)
            b_v += sig_m**2 * g.T @ g
        wp = jp / sig_rel**2
        h_p += jp.T @ wp
        # Cross: cov(dv, drel_a) = -sigma_m^2 U_a D (the marker's noise, in both).
        n = e.t.size
        for a, u in enumerate((ux, uy)):
            b_x += -(sig_m**2) * (wv.T @ (u[:, None] * (d @ wp[a * n : (a + 1) * n])))
    head = np.linalg.inv(h_v) @ b_v @ np.linalg.inv(h_v)
    h = h_v + h_p
    b = b_v + h_p + b_x + b_x.T  # the point term's B is its H: weights = 1/variance, iid
    both = np.linalg.inv(h) @ b @ np.linalg.inv(h)
    return {"sigma_m": sig_m, "sigma_rel": sig_rel, "head": head, "both": both}


def amplitudes(data, model: CompiledModel, gains: tuple[float, ...] = (GAIN, 0.67)) -> list[tuple[str, list[float]]]:
    """Per run: the tip's world amplitude about the marker, measured and modelled at each gain (truth's hydro)."""
    rows = []
    for e in data.identify:
        marker = np.column_stack([e.x, e.y])
        normal = travel_normal(e.t, marker, e.frequency_hz)
        values = [lateral_amplitude(e.t, e.points["tail_tip"] - marker, normal)]
        for k in gains:
            s = simulate(
                e.frequency_hz,
                e.amplitude_m,
                e.bias_rad,
                duration=float(e.t[-1]),
                rate=50.0,
                step=STEP,
                heading0=e.heading0_rad,
                **TRUTH,
                k1=k,
                k2=k,
            )
            tip = point_tracks(model, s.states, s.p, [TIP])[:, 0]
            values.append(lateral_amplitude(e.t, tip - np.column_stack([s.x, s.y]), normal))
        rows.append((e.name, values))
    return rows


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m bench.tracked_points", description=__doc__.splitlines()[0])
    ap.add_argument("--keep", type=Path, help="write the synthetic set here (default a scratch folder)")
    ap.add_argument("--duration", type=float, default=20.0, help="seconds per run (default 20)")
    args = ap.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        folder = make_set(args.keep or Path(tmp) / "set", 0.001, 0.002, args.duration)
        data = load_dataset(folder)
        out = predict(data, compiled())
        amps = amplitudes(data, compiled())
    print(f"set: {len(data.identify)} straight runs of {args.duration:g} s, k = {GAIN}, marker noise 1 mm, tip 2 mm")
    expected = np.hypot(0.001, 0.002)
    print(
        f"noise estimated: marker {1000 * out['sigma_m']:.3f} mm (true 1.000), tip - marker "
        f"{1000 * out['sigma_rel']:.3f} mm (true {1000 * expected:.3f})"
    )
    print(f"{'parameter':>10} {'truth':>7} {'head only':>11} {'with tip':>10} {'ratio':>6}  (95% half-widths)")
    for j, name in enumerate(DIRECTIONS):
        a, b = (Z95 * float(np.sqrt(out[k][j, j])) for k in ("head", "both"))
        truth = GAIN if name == "wire_gain" else TRUTH[name]
        print(f"{name:>10} {truth:7.3g} {a:11.4g} {b:10.4g} {b / a:6.3f}")
    print(f"tip amplitude about the marker, world frame [mm]: {'run':>6} {'measured':>9} {'k=1.2':>6} {'k=0.67':>7}")
    for name, (meas, true_k, assumed) in amps:
        print(f"{'':>49}{name:>6} {1000 * meas:9.1f} {1000 * true_k:6.1f} {1000 * assumed:7.1f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
