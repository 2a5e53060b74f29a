"""Measured against simulated servo power, and the servo loss model fitted from measured P1, P2.

After the hydrodynamic fit, every experiment whose CSV has P1, P2 columns (DATA.md) is
simulated once more at the fitted parameters; the generated ``servo`` function gives the
reel torques tau and mechanical powers P at its sample times (the RK4 states sampled by
the Setup's own interpolation). Then:

Loss fit (``fit_loss``)
    per servo, weighted least squares of the measured P_i on the regressors of
    model/servo_loss.py (1, tau_i^2, max(P_i, 0), min(P_i, 0)) over the identify-role
    experiments with P columns, with the trapezoid weights of Eq. 22 (gaps weigh 0). The
    coefficients are (P0, c_cu, 1/eta, regen). Covariance: the sandwich
    (X'WX)^-1 B (X'WX)^-1 with B the Newey-West (Bartlett, uncertainty.LAG_S) covariance
    of the score w_j x_j r_j within each experiment, as the hydrodynamic fit's
    score_covariance: residuals left by a model error repeat with the tail beat and are
    not independent. Intervals +-1.96 sigma; eta's is the image of 1/eta's interval (its
    sigma by the delta method). A regressor that is zero throughout (a servo never
    back-driven) leaves its coefficient unidentifiable: it is held at 0 and named.

Propagation (``propagate``)
    the regressors are simulated at the fitted hydrodynamic parameters lambda, which are
    uncertain themselves: a torque off by a misfit drag coefficient biases the loss fit
    however much power data there are. The coefficients' Jacobian G = d beta / d lambda
    (central differences, two simulations per free parameter) carries the hydrodynamic
    fit's covariance over: Cov = Cov(beta | lambda) + G Cov(lambda) G^T, the two parts
    independent because the power noise is independent of the camera's. ``sigma`` and
    ``ci95`` are the total; ``sigma_given_hydrodynamics`` the regression's part alone.

Comparison (``compare``)
    per experiment and servo, over the last whole CPG cycle of the samples (found from the
    simulated phase xi_1, as model/servo.py does): the mean and the peak-to-peak
    (max - min over the cycle's samples) of the measured, the mechanical and (with a loss
    fit) the electrical power; over the whole record, the RMS and mean absolute error of
    the measured against the mechanical and the electrical power.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from werofi_cg.identify.runs import Setup
from werofi_cg.identify.uncertainty import LAG_S, blocks, score_covariance
from werofi_cg.model.compiled import CompiledModel
from werofi_cg.model.servo import evaluate, last_cycle, window_mean
from werofi_cg.model.servo_loss import NAMES, regressors

Z95 = 1.959963984540054
MODEL_TEXT = (
    "P_el,i = P0_i + c_cu_i tau_i^2 + max(P_i, 0) / eta_i + regen_i min(P_i, 0) per servo i, with tau_i and "
    "P_i = tau_i dA_i/dt the model's reel torque and mechanical power at the fitted parameters"
)
COVARIANCE_TEXT = (
    f"weighted least squares (trapezoid weights); sandwich covariance with Newey-West (Bartlett, {LAG_S:g} s) "
    "within each experiment; plus the hydrodynamic fit's covariance carried over by d(coefficients)/d(parameters) "
    "(central differences), when propagated"
)


@dataclass(frozen=True)
class ServoTrack:
    """One experiment's measured and simulated servo power at its samples, each (n, 2)."""

    setup: Setup
    tau: np.ndarray
    mechanical: np.ndarray
    measured: np.ndarray
    cycle: tuple[float, float] | None  # the last whole CPG cycle [t_a, t_b] of the samples


@dataclass(frozen=True)
class LossFit:
    """The fitted loss model: coefficients (P0, c_cu, 1/eta, regen) and their covariance, per servo."""

    coef: tuple[np.ndarray, np.ndarray]
    cov: tuple[np.ndarray, np.ndarray]  # the total: the regression's, plus the hydrodynamics' when propagated
    cov_regression: tuple[np.ndarray, np.ndarray]  # Cov(beta | lambda)
    unidentified: tuple[tuple[str, ...], tuple[str, ...]]  # coefficients held at 0 (zero regressor)
    rms_W: tuple[float, float]  # noqa: N815 - the residuals' weighted RMS on the fitted experiments

    def electrical(self, tau: np.ndarray, power: np.ndarray) -> np.ndarray:
        """Predicted electrical power (n, 2) [W]."""
        return np.column_stack([regressors(tau[:, i], power[:, i]) @ self.coef[i] for i in range(2)])

    def with_hydrodynamics(self, g: tuple[np.ndarray, np.ndarray], cov_lambda: np.ndarray) -> LossFit:
        """The same fit with the hydrodynamic covariance carried over by G = d beta / d lambda (4 x n each)."""
        cov = tuple(self.cov_regression[i] + g[i] @ cov_lambda @ g[i].T for i in range(2))
        return dataclasses.replace(self, cov=cov)

    def table(self) -> dict[str, dict[str, object]]:
        """``parameters``, ``ci95``, ``sigma`` by name (P0_1, P0_2, c_cu_1, ...), eta from 1/eta.

        An unidentified coefficient is None throughout; so is an end of eta's interval where
        1/eta's interval reaches 0 or below (eta unbounded).
        """
        out: dict[str, dict[str, object]] = {"parameters": {}, "ci95": {}, "sigma": {}}
        for i in range(2):
            sig = np.sqrt(np.maximum(np.diag(self.cov[i]), 0.0))
            for k, name in enumerate(NAMES):
                key, c, s = f"{name}_{i + 1}", float(self.coef[i][k]), float(sig[k])
                lo, hi = c - Z95 * s, c + Z95 * s
                if key in self.unidentified[i] or (name == "eta" and c == 0):
                    value, sigma, interval = None, None, [None, None]
                elif name == "eta":
                    value, sigma = 1.0 / c, s / c**2
                    interval = [1.0 / hi if hi > 0 else None, 1.0 / lo if lo > 0 else None]
                else:
                    value, sigma, interval = c, s, [lo, hi]
                out["parameters"][key] = value
                out["ci95"][key] = interval
                out["sigma"][key] = sigma
        return out


def has_power(setup: Setup) -> bool:
    """Whether the experiment's CSV has P columns (the data set's reader asks for both or neither)."""
    return setup.experiment.P1 is not None and setup.experiment.P2 is not None


def simulate_servo(model: CompiledModel, setups: list[Setup], params: dict[str, float]) -> list[ServoTrack]:
    """Servo torques and powers at the samples of the experiments with P columns, at ``params`` (by name)."""
    tracks = []
    i_xi1 = model.state_index("xi1")
    for s in setups:
        if not has_power(s):
            continue
        p = np.array(s.p, dtype=float)
        for name, value in params.items():
            p[model.index(name)] = value
        states, _ = model.simulate_steps(s.x0, p, s.step, s.n_steps, with_start=True)
        at = np.asarray(s.sample @ states)
        out = evaluate(model, at, p)
        tracks.append(ServoTrack(s, out["tau"], out["P"], np.column_stack([s.experiment.P1, s.experiment.P2]), None))
        tracks[-1] = _with_cycle(tracks[-1], at[:, i_xi1])
    return tracks


def _with_cycle(track: ServoTrack, xi1: np.ndarray) -> ServoTrack:
    t = track.setup.t
    running = (t - track.setup.experiment.t0_s) > 0  # before the CPG starts its phase stands still
    try:
        cycle = last_cycle(t[running], xi1[running])
    except ValueError:
        cycle = None
    return ServoTrack(track.setup, track.tau, track.mechanical, track.measured, cycle)


def fit_loss(tracks: list[ServoTrack]) -> LossFit:
    """The loss model fitted to the measured power of ``tracks`` (module docstring), both servos."""
    groups, rates = blocks([t.setup for t in tracks])
    w = np.concatenate([t.setup.weights for t in tracks])
    coefs, covs, dropped, rms = [], [], [], []
    for i in range(2):
        x = np.vstack([regressors(t.tau[:, i], t.mechanical[:, i]) for t in tracks])
        y = np.concatenate([t.measured[:, i] for t in tracks])
        keep = np.max(np.abs(x), axis=0) > 0
        xk = x[:, keep]
        a = xk.T @ (w[:, None] * xk)
        ck = np.linalg.solve(a, xk.T @ (w * y))
        r = y - xk @ ck
        a_inv = np.linalg.inv(a)
        cov_k = a_inv @ score_covariance((w * r)[:, None] * xk, groups, rates) @ a_inv
        coef, cov = np.zeros(len(NAMES)), np.zeros((len(NAMES), len(NAMES)))
        coef[keep], cov[np.ix_(keep, keep)] = ck, cov_k
        coefs.append(coef)
        covs.append(cov)
        dropped.append(tuple(f"{n}_{i + 1}" for n, k in zip(NAMES, keep) if not k))
        rms.append(float(np.sqrt(np.sum(w * r**2) / np.sum(w))))
    cov = (covs[0], covs[1])
    return LossFit((coefs[0], coefs[1]), cov, cov, (dropped[0], dropped[1]), (rms[0], rms[1]))


def propagate(
    model: CompiledModel, setups: list[Setup], params: dict[str, float], names: list[str]
) -> tuple[np.ndarray, np.ndarray]:
    """G = d beta / d lambda per servo (4 x len(names)), central differences over the fitted runs."""
    cols: list[list[np.ndarray]] = [[], []]
    for name in names:
        h = 1e-4 * max(abs(params[name]), 1e-2)
        betas = []
        for sign in (1.0, -1.0):
            moved = dict(params) | {name: params[name] + sign * h}
            betas.append(fit_loss(simulate_servo(model, setups, moved)).coef)
        for i in range(2):
            cols[i].append((betas[0][i] - betas[1][i]) / (2 * h))
    empty = np.zeros((len(NAMES), 0))
    return tuple(np.column_stack(c) if c else empty for c in cols)


def _measures(t: np.ndarray, power: np.ndarray, cycle: tuple[float, float] | None) -> dict[str, list | None]:
    if cycle is None:
        return {"mean_W": None, "ptp_W": None}
    inside = (t >= cycle[0]) & (t <= cycle[1])
    return {
        "mean_W": [window_mean(t, power[:, i], *cycle) for i in range(2)],
        "ptp_W": [float(np.ptp(power[inside, i])) for i in range(2)],
    }


def _errors(w: np.ndarray, e: np.ndarray) -> dict[str, list[float]]:
    return {
        "rms_W": [float(np.sqrt(np.sum(w * e[:, i] ** 2) / np.sum(w))) for i in range(2)],
        "mean_abs_W": [float(np.sum(w * np.abs(e[:, i])) / np.sum(w)) for i in range(2)],
    }


def compare(track: ServoTrack, loss: LossFit | None) -> dict[str, object]:
    """One experiment's power comparison (module docstring) as plain data for fit.json."""
    t, w = track.setup.t, track.setup.weights
    out: dict[str, object] = {
        "name": track.setup.name,
        "role": track.setup.experiment.role,
        "cycle_s": None if track.cycle is None else list(track.cycle),
        "measured": _measures(t, track.measured, track.cycle),
        "mechanical": _measures(t, track.mechanical, track.cycle),
    }
    errors = {"mechanical": _errors(w, track.measured - track.mechanical)}
    if loss is not None:
        electrical = loss.electrical(track.tau, track.mechanical)
        out["electrical"] = _measures(t, electrical, track.cycle)
        errors["electrical"] = _errors(w, track.measured - electrical)
    out["error"] = errors
    return out


@dataclass(frozen=True)
class ServoPower:
    """What a fit says about servo power: the tracks, the loss fit (None: no identify run has P), the record."""

    tracks: list[ServoTrack]
    loss: LossFit | None
    record: dict[str, object]


def assess(
    model: CompiledModel,
    setups: list[Setup],
    params: dict[str, float],
    hydrodynamics: tuple[list[str], np.ndarray] | None = None,
) -> ServoPower | None:
    """Simulate, fit the loss model on the identify-role runs, compare every run; None without P columns.

    ``hydrodynamics``: the free parameters' names and covariance (lambda units) to propagate
    (module docstring); None takes ``params`` as exact.
    """
    tracks = simulate_servo(model, setups, params)
    if not tracks:
        return None
    fitted = [t for t in tracks if t.setup.experiment.role == "identify"]
    record: dict[str, object] = {"model": MODEL_TEXT, "fitted_on": [t.setup.name for t in fitted]}
    try:
        loss = fit_loss(fitted) if fitted else None
        if loss is not None and hydrodynamics is not None:
            names, cov_lambda = hydrodynamics
            g = propagate(model, [t.setup for t in fitted], params, names)
            loss = loss.with_hydrodynamics(g, np.asarray(cov_lambda, dtype=float))
    except np.linalg.LinAlgError:  # e.g. runs so short or alike that tau^2 and P are collinear
        loss = None
        record["not_fitted"] = "the regressors 1, tau^2, max(P, 0), min(P, 0) are collinear on these runs"
    if loss is not None:
        record |= loss.table()
        given = dataclasses.replace(loss, cov=loss.cov_regression).table()["sigma"]
        record["sigma_given_hydrodynamics"] = given
        record["hydrodynamics_propagated"] = hydrodynamics is not None
        record["unidentified"] = [n for names in loss.unidentified for n in names]
        record["rms_residual_W"] = list(loss.rms_W)
        record["covariance"] = COVARIANCE_TEXT
    record["experiments"] = [compare(t, loss) for t in tracks]
    return ServoPower(tracks, loss, record)


def assess_fit(fit: object) -> ServoPower | None:
    """``assess`` at an Identification's fitted parameters, over its identify and validate runs.

    The fit's covariance of its free parameters is propagated into the loss model's intervals.
    """
    hydro = (list(fit.names_), fit.uncertainty_.covariance)
    return assess(fit.model_, [*fit.setups_, *fit.validate_setups_], dict(fit.params_), hydro)


__all__ = [
    "LossFit",
    "ServoPower",
    "ServoTrack",
    "assess",
    "assess_fit",
    "compare",
    "fit_loss",
    "propagate",
    "simulate_servo",
]
