"""``python -m werofi_cg.synth``: write a synthetic data set (DATA.md format) from the model.

Every experiment is a swim from rest (MODEL.md Sec. 2): O_0 at the origin, the CPG at
zero, Phi at its rest angle and Theta = the experiment's heading, simulated with
:func:`werofi_cg.swim.simulate` and sampled at the output rate from t = 0. Each CSV holds
t, x, y of the marker (default the head CM, MODEL.md Sec. 5) with iid Gaussian position
noise added, and optionally the model's exact marker speed, reel angles A1, A2 and servo
powers P1, P2 drawn through a servo loss model (model/servo_loss.py) with iid Gaussian noise.

The noise comes from one ``numpy.random.default_rng(seed)`` for the whole set: for each
experiment in order, ``rng.normal(0, noise, size=(n, 2))`` is drawn and its columns are
added to x and y. Positions are written to 1 micrometre (``%.6f``), so a set is
byte-reproducible from its seed. The power noise comes from a second generator,
``numpy.random.default_rng([seed, 1])``, ``normal(0, power_noise, size=(n, 2))`` per
experiment in order, so adding P columns leaves x and y as they were.

Besides ``dataset.toml`` (DATA.md keys only, so a reader sees what an experimenter
would know) the folder gets ``synth.json``: the ground truth, i.e. every parameter by
name, the noise, seed, rates, the experiment specs and the command line that made it.

The ``paper`` preset is the paper's identification set (nine straight runs at
f = 1.00, 1.25, ..., 3.00 Hz, a = 8.5 cm) plus its two validation runs. Unlike the
paper, run k starts at heading k * 40 degrees: in a pool with a current (the
``water_current`` effect, u_cx, u_cy) the fish then meets the current from nine
directions, so the drift it causes is visible in the data instead of hiding in the
drag coefficients.
"""

from __future__ import annotations

import json
import os
import shlex
from dataclasses import asdict
from pathlib import Path

import numpy as np

from werofi_cg import limits
from werofi_cg.errors import SimulationError, UsageError
from werofi_cg.measurements.dataset import (
    CPG_KEYS,
    MANIFEST,
    MIN_TAIL_BEATS,
    DataError,
    load_dataset,
)
from werofi_cg.measurements.formats import TRUTH, manifest_text, track_csv
from werofi_cg.measurements.specs import (
    DEFAULT_AMPLITUDE,
    DEFAULT_DURATION,
    DEFAULT_NOISE,
    DEFAULT_RATE,
    DEFAULT_STEP,
    PRESETS,
    SPEC_KEYS,
    Spec,
    finite,
    paper_preset,
    parse_spec,
    positive,
)
from werofi_cg.model.compiled import CompiledModel, compiled
from werofi_cg.model.fingerprint import dynamics_fingerprint
from werofi_cg.model.points import BodyPoint, point_tracks
from werofi_cg.model.servo_loss import ServoLoss
from werofi_cg.model.simulation import Swim, simulate
from werofi_cg.outputs import claim

__all__ = [
    "DEFAULT_AMPLITUDE",
    "DEFAULT_DURATION",
    "DEFAULT_NOISE",
    "DEFAULT_RATE",
    "DEFAULT_STEP",
    "DEMO",
    "PRESETS",
    "SPEC_KEYS",
    "TRUTH",
    "Spec",
    "make_dataset",
    "paper_preset",
    "parse_spec",
    "reel_angles",
]

#: The bundled demo set (see ``python -m werofi_cg.synth --help`` for how it was made).
DEMO = Path(__file__).resolve().parents[1] / "data" / "demo"
#: Set per experiment from f, a and b; a global override would make the manifest lie.
PER_EXPERIMENT = ("nu1", "nu2", "gamma1", "gamma2", "b1", "b2")


def _check_params(model: CompiledModel, params: dict[str, float]) -> np.ndarray:
    """Shared parameter vector from the defaults and ``params``; names and values checked by the model."""
    for name in params:
        if name in PER_EXPERIMENT:
            raise UsageError(
                f"parameter '{name}' is set per experiment (f, a, b of --experiment); "
                "it cannot be overridden for the whole set"
            )
    return model.params(**params)


def _samples(duration: float, rate: float) -> int:
    # The same grid swim.simulate samples on: 0, 1/rate, ... up to the duration.
    return len(np.arange(0.0, duration + 1e-9, 1.0 / rate))


def _check_experiments(experiments: list[Spec], duration: float, rate: float) -> list[Spec]:
    if not experiments:
        raise UsageError("no experiments: give --preset paper or at least one --experiment")
    seen: dict[str, str] = {}
    for spec in experiments:
        if not isinstance(spec, Spec):
            raise UsageError(f"experiments must be Spec instances, got {type(spec).__name__}")
        # Case-insensitive: on macOS and Windows F1.csv and f1.csv are the same file.
        key = spec.name.lower()
        if key in seen:
            raise UsageError(f"duplicate experiment name {spec.name!r} (also {seen[key]!r})")
        seen[key] = spec.name
        d = spec.duration if spec.duration is not None else duration
        limits.check_rows(d * rate + 1, f"experiment {spec.name} ({d:g} s at {rate:g} Hz)")  # before any array
        n = _samples(d, rate)
        span = (n - 1) / rate
        if span * spec.f < MIN_TAIL_BEATS or n < 5:
            # load_dataset would refuse the set; say why before any work.
            raise UsageError(
                f"experiment {spec.name}: {span:g} s sampled at {rate:g} Hz is {span * spec.f:.3g} "
                f"tail beats at f = {spec.f:g} Hz; need at least {MIN_TAIL_BEATS:g} beats "
                "and 5 samples (raise the duration)"
            )
    return [s if s.duration is not None else Spec(**{**asdict(s), "duration": duration}) for s in experiments]


# --------------------------------------------------------------------------- writing


def _loss_truth(loss: ServoLoss, noise: float) -> dict[str, object]:
    """synth.json's record of the servo loss model behind P1, P2."""
    return {
        "servo_loss": loss.as_dict(),
        "power_noise_w": noise,
        "power_noise_draw": "numpy.random.default_rng([seed, 1]).normal(0, power_noise_w, size=(samples, 2)) "
        "per experiment in order; column 0 added to P1, column 1 to P2",
    }


def reel_angles(model: CompiledModel, states: np.ndarray, p: np.ndarray) -> np.ndarray:
    """Reel angles A1, A2 at ``states`` from the compiled 'shape' function.

    Parameters
    ----------
    model : CompiledModel
        The compiled model.
    states : numpy.ndarray
        (n, 14) full states.
    p : numpy.ndarray
        The parameter vector of the run.

    Returns
    -------
    numpy.ndarray
        (n, 2) reel angles [rad], what the servos would log (the servo delay ``d`` included).
    """
    f = model.function("shape").map(states.shape[0])
    return np.asarray(f(states.T, p)[0]).T


def _equivalent_command(
    out: Path,
    runs: list[Spec],
    params: dict[str, float],
    noise: float,
    seed: int,
    rate: float,
    step: float,
    speed_column: bool,
    reels: bool,
    name: str,
    loss: tuple[ServoLoss, float] | None = None,
) -> str:
    """A command line that makes the same set, for sets made through the Python API."""
    args = ["python", "-m", "werofi_cg.synth", "--out", str(out), "--name", name]
    for s in runs:
        spec = (
            f"name={s.name},f={s.f!r},a={s.a!r},b={s.b!r},heading={s.heading!r},role={s.role},duration={s.duration!r}"
        )
        args += ["--experiment", spec]
    for k, v in params.items():
        args += ["--set", f"{k}={v!r}"]
    args += ["--noise", repr(noise), "--seed", str(seed), "--rate", repr(rate), "--step", repr(step)]
    args += ["--speed-column"] * speed_column + ["--reels"] * reels
    if loss is not None:
        values = ",".join(f"{k}={v!r}" for k, v in loss[0].as_dict().items())
        args += ["--servo-loss", f"{values},noise={loss[1]!r}"]
    return shlex.join(args)


def servo_power(swim: Swim, loss: ServoLoss, noise: np.ndarray) -> np.ndarray:
    """Electrical servo powers P1, P2 (n, 2) [W] at the swim's output times: the loss model plus ``noise``."""
    track = swim.servo_track()
    return loss.electrical(track["tau"], track["P"]) + noise


def _points_truth(points: tuple[BodyPoint, ...], noise: float) -> dict[str, object]:
    """synth.json's record of the extra points (none: nothing, so sets without points stay as they were)."""
    if not points:
        return {}
    return {"points": [{"name": p.name, "link": p.link, "at": list(p.at)} for p in points], "point_noise_m": noise}


def make_dataset(
    out: Path,
    experiments: list[Spec] | None = None,
    params: dict[str, float] | None = None,
    noise: float = DEFAULT_NOISE,
    seed: int = 0,
    rate: float = DEFAULT_RATE,
    duration: float = DEFAULT_DURATION,
    step: float = DEFAULT_STEP,
    speed_column: bool = False,
    reels: bool = False,
    force: bool = False,
    name: str | None = None,
    *,
    command: str | None = None,
    servo_loss: ServoLoss | None = None,
    power_noise: float = 0.0,
    points: tuple[BodyPoint, ...] = (),
    point_noise: float | None = None,
) -> Path:
    """Simulate ``experiments`` and write them as a data set (DATA.md) with its truth (synth.json).

    Parameters
    ----------
    out : Path
        The data set folder; created if missing (its parent must exist).
    experiments : list of Spec or None
        The runs, in order; None is :func:`paper_preset`.
    params : dict of str to float or None
        Model or effect parameters by name (e.g. ``{"u_cx": 0.02}``), shared by all runs;
        validated by the model. nu1, nu2, gamma1, gamma2, b1, b2 come from each Spec.
    noise : float
        Standard deviation [m] of the iid Gaussian noise on x and y; 0 for none.
    seed : int
        Seed of the one ``numpy.random.default_rng`` that draws all the noise.
    rate : float
        Output sample rate [Hz]. Sampling is exact when 1 / (rate * step) is a whole
        number; otherwise the states are interpolated linearly between RK4 steps.
    duration : float
        Simulated time [s] of runs whose Spec has none.
    step : float
        RK4 step [s].
    speed_column : bool
        Also write the model's exact marker speed (column ``speed``, noise-free).
    reels : bool
        Also write the reel angles A1, A2 from the model (noise-free).
    force : bool
        Replace a set synth wrote earlier in ``out`` (its files only, unchanged since:
        :func:`werofi_cg.outputs.claim`); without it, refuse. A measured set is never replaced.
    name : str or None
        The data set's name; default the folder's name.
    command : str or None
        Command line recorded in synth.json; default an equivalent ``python -m
        werofi_cg.synth`` call.
    servo_loss : ServoLoss or None
        Also write P1, P2: the electrical power this loss model draws for the model's
        torques and mechanical powers, plus iid Gaussian noise of std ``power_noise`` [W].
    points : tuple of BodyPoint
        Also write these points' world positions (columns ``<name>_x, <name>_y``, the manifest's
        ``[points]``) with iid Gaussian noise of std ``point_noise`` [m] (default ``noise``), drawn
        from ``numpy.random.default_rng([seed, 2])`` per experiment in order, (n, 2 per point).

    Returns
    -------
    Path
        ``out``.

    Raises
    ------
    UsageError
        Bad settings, or ``out`` not writable or already holding a set (without ``force``,
        or one synth did not write); nothing is written.
    SimulationError
        A run blew up (step too coarse); nothing is written.

    Over 60 lines: the checks, the simulations, the truth record and the claim of one data set,
    in the order they happen.
    """
    out = Path(out)
    params = {} if params is None else {str(k): v for k, v in params.items()}
    noise = finite("noise", noise)
    if noise < 0:
        raise UsageError(f"noise must be >= 0 (a standard deviation in metres), got {noise:g}")
    if isinstance(seed, bool) or not isinstance(seed, int | np.integer) or seed < 0:
        raise UsageError(f"seed must be a non-negative integer, got {seed!r}")
    power_noise = finite("power_noise", power_noise)
    if power_noise < 0:
        raise UsageError(f"power_noise must be >= 0 (a standard deviation in W), got {power_noise:g}")
    rate = positive("rate", rate)
    duration = positive("duration", duration)
    step = positive("step", step)
    name = (out.resolve().name or "synthetic") if name is None else name
    if not isinstance(name, str) or not name.strip() or not name.isprintable():
        raise UsageError(f"data set name must be a non-empty string of printable characters, got {name!r}")
    runs = _check_experiments(paper_preset() if experiments is None else list(experiments), duration, rate)
    for s in runs:
        if step > s.duration:
            raise UsageError(f"experiment {s.name}: step {step:g} s must not exceed its duration {s.duration:g} s")
    model = compiled()
    p_shared = _check_params(model, params)
    files = [f"{s.name}.csv" for s in runs]
    # The manifest first (it is what --force is about), then any file of the set; checked before any work.
    with claim(out, "synth", force, expected=[MANIFEST, TRUTH, *files]) as claimed:
        shared = model.as_dict(p_shared)
        marker = (shared["marker_x"], shared["marker_y"])
        cpg = {k: shared[k] for k in CPG_KEYS if k in params}
        rng = np.random.default_rng(int(seed))
        rng_power = np.random.default_rng([int(seed), 1])  # its own stream: x, y as without P columns
        rng_points = np.random.default_rng([int(seed), 2])
        point_noise = noise if point_noise is None else finite("point_noise", point_noise)
        texts: dict[str, str] = {}
        records = []
        for s, file in zip(runs, files, strict=True):
            try:
                swim = simulate(
                    frequency=s.f,
                    amplitude=s.a,
                    bias=s.b,
                    duration=s.duration,
                    rate=rate,
                    step=step,
                    heading0=s.heading,
                    **params,
                )
            except SimulationError as exc:
                raise SimulationError(f"experiment {s.name}: {exc}") from None
            # Drawn even when noise is 0, so the noise of a run does not depend on the others' settings.
            noise_xy = rng.normal(0.0, noise, size=(len(swim.t), 2))
            reel = reel_angles(model, swim.states, swim.p) if reels else None
            power = None
            if servo_loss is not None:
                power = servo_power(swim, servo_loss, rng_power.normal(0.0, power_noise, size=(len(swim.t), 2)))
            xy = point_tracks(model, swim.states, swim.p, points) if points else np.zeros((len(swim.t), 0, 2))
            xy = xy + rng_points.normal(0.0, point_noise, size=xy.shape)
            tracked = {pt.name: xy[:, k] for k, pt in enumerate(points)}
            texts[file] = track_csv(swim, noise_xy, rate, speed=speed_column, reels=reel, power=power, points=tracked)
            records.append({**asdict(s), "file": file, "samples": len(swim.t), "parameters": model.as_dict(swim.p)})

        if command is None:
            loss = None if servo_loss is None else (servo_loss, power_noise)
            command = _equivalent_command(
                out, runs, params, noise, int(seed), rate, step, speed_column, reels, name, loss
            ) + "".join(f" --point {p.name}={p.link}:{p.at[0]!r},{p.at[1]!r}" for p in points)
        truth = {
            "generator": "werofi_cg.synth",
            "command": command,
            "model_c_sha256": model.manifest.get("c_sha256"),
            "model_dynamics": dynamics_fingerprint(model),  # what the tracks depend on (model/fingerprint.py)
            "name": name,
            "noise_m": noise,
            "seed": int(seed),
            "rate_hz": rate,
            "step_s": step,
            "duration_s": duration,
            "speed_column": bool(speed_column),
            "reels": bool(reels),
            **({} if servo_loss is None else _loss_truth(servo_loss, power_noise)),
            "noise_draw": "numpy.random.default_rng(seed).normal(0, noise_m, size=(samples, 2)) per experiment "
            "in order; column 0 added to x, column 1 to y",
            "marker": list(marker),
            **_points_truth(points, point_noise),
            "set": {k: float(v) for k, v in params.items()},
            "parameters": shared,
            "parameters_note": "shared by all runs; nu1, nu2, gamma1, gamma2, b1, b2 come from each run's f, a, b: "
            "experiments[i].parameters is the exact vector of run i",
            "experiments": records,
        }
        texts[TRUTH] = json.dumps(truth, indent=2) + "\n"
        texts[MANIFEST] = manifest_text(name, runs, rate, marker, cpg, points)
        for file, text in texts.items():
            (claimed.staging / file).write_text(text, encoding="utf-8")
            os.chmod(claimed.staging / file, 0o644)
        try:
            # The set must pass the reader it is made for; check before it becomes visible.
            load_dataset(claimed.staging, require_identify=False)
        except DataError as exc:
            raise UsageError(
                f"the generated set does not pass load_dataset: {str(exc).replace(str(claimed.staging), str(out))}"
            ) from None
        claimed.publish()  # dataset.toml last, so it never names a missing CSV
    return out
