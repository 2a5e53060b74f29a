"""``python -m werofi_cg.synth``: write a synthetic data set (DATA.md format) from the model.

Every experiment is a swim from rest (MODEL.md Sec. 2): O_0 at the origin, the CPG at
zero, Phi at its rest angle and Theta = the experiment's heading, simulated with
:func:`werofi_cg.swim.simulate` and sampled at the output rate from t = 0. Each CSV holds
t, x, y of the marker (default the head CM, MODEL.md Sec. 5) with iid Gaussian position
noise added, and optionally the model's exact marker speed and reel angles A1, A2.

The noise comes from one ``numpy.random.default_rng(seed)`` for the whole set: for each
experiment in order, ``rng.normal(0, noise, size=(n, 2))`` is drawn and its columns are
added to x and y. Positions are written to 1 micrometre (``%.6f``), so a set is
byte-reproducible from its seed.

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

import io
import json
import math
import os
import re
import shlex
import shutil
import tempfile
from dataclasses import asdict, dataclass, fields
from pathlib import Path

import numpy as np

from werofi_cg.errors import SimulationError, UsageError
from werofi_cg.measurements.dataset import (
    CPG_KEYS,
    MANIFEST,
    MAX_AMPLITUDE_M,
    MIN_TAIL_BEATS,
    ROLES,
    DataError,
    load_dataset,
)
from werofi_cg.model.compiled import CompiledModel, compiled
from werofi_cg.model.simulation import Swim, simulate

TRUTH = "synth.json"
#: The bundled demo set (see ``python -m werofi_cg.synth --help`` for how it was made).
DEMO = Path(__file__).resolve().parents[1] / "data" / "demo"
#: Set per experiment from f, a and b; a global override would make the manifest lie.
PER_EXPERIMENT = ("nu1", "nu2", "gamma1", "gamma2", "b1", "b2")
#: Safe as a file name on every OS, and readable in a manifest.
NAME_RE = re.compile(r"[A-Za-z0-9][A-Za-z0-9._-]{0,99}")
POSITION_FMT = "%.6f"  # 1 micrometre, far below any camera's resolution
VALUE_FMT = "%.6f"  # speed [m/s] and reel angles [rad]
TIME_FMT = "%.4f"

DEFAULT_AMPLITUDE = 0.085
DEFAULT_NOISE = 0.001
DEFAULT_RATE = 50.0
DEFAULT_DURATION = 30.0
DEFAULT_STEP = 1 / 300


def _finite(name: str, value: object) -> float:
    # bool is an int: True as a frequency is a typo, not 1 Hz.
    if isinstance(value, bool):
        raise UsageError(f"{name} must be a number, got {value!r}")
    try:
        v = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise UsageError(f"{name} must be a number, got {value!r}") from None
    if not math.isfinite(v):
        raise UsageError(f"{name} must be finite, got {value!r}")
    return v


def _positive(name: str, value: object) -> float:
    v = _finite(name, value)
    if v <= 0:
        raise UsageError(f"{name} must be a positive number, got {value!r}")
    return v


@dataclass(frozen=True)
class Spec:
    """One synthetic experiment.

    Parameters
    ----------
    name : str
        Unique within the set; also the CSV's name (``<name>.csv``), so letters, digits,
        ``.``, ``_`` and ``-`` only.
    f : float
        Swing frequency [Hz] (nu_1 = nu_2 = f).
    a : float
        Tail-tip amplitude [m] (gamma_i = gamma_ref_i * a / 0.085 m).
    b : float
        CPG offset b_1 = b_2 [rad]; non-zero turns.
    heading : float
        Initial heading Theta [rad].
    role : {"identify", "validate"}
        Whether the run is for identification or held out.
    duration : float or None
        Simulated time [s]; None takes the set's duration.

    Raises
    ------
    UsageError
        If a field is out of range; the message names it.
    """

    name: str
    f: float
    a: float = DEFAULT_AMPLITUDE
    b: float = 0.0
    heading: float = 0.0
    role: str = "identify"
    duration: float | None = None

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not NAME_RE.fullmatch(self.name):
            raise UsageError(
                f"experiment name {self.name!r}: expected 1-100 letters, digits, '.', '_' or '-', "
                "starting with a letter or digit (it becomes the CSV file name)"
            )
        label = f"experiment {self.name}"
        object.__setattr__(self, "f", _positive(f"{label}: f", self.f))
        a = _positive(f"{label}: a", self.a)
        if a > MAX_AMPLITUDE_M:
            # The reader refuses these too (they look like centimetres): say so before simulating.
            raise UsageError(f"{label}: a = {a:g} m is longer than the tail; expected metres")
        object.__setattr__(self, "a", a)
        object.__setattr__(self, "b", _finite(f"{label}: b", self.b))
        object.__setattr__(self, "heading", _finite(f"{label}: heading", self.heading))
        if self.role not in ROLES:
            raise UsageError(f"{label}: role must be 'identify' or 'validate', got {self.role!r}")
        if self.duration is not None:
            object.__setattr__(self, "duration", _positive(f"{label}: duration", self.duration))


SPEC_KEYS = tuple(f.name for f in fields(Spec))


def parse_spec(text: str) -> Spec:
    """An ``--experiment`` value, ``key=value`` pairs separated by commas, as a :class:`Spec`.

    Parameters
    ----------
    text : str
        E.g. ``"name=turn,f=2,b=0.47,role=validate"``. Keys: name, f (required), a, b,
        heading, role, duration. Without ``name`` the run is called ``f<f:.2f>``.

    Returns
    -------
    Spec

    Raises
    ------
    UsageError
        Unknown or repeated key, missing f, a value that is not a number, a bad role.
    """
    where = f"--experiment {text!r}"
    values: dict[str, str] = {}
    for item in text.split(","):
        key, sep, value = (s.strip() for s in item.partition("="))
        if not sep or not key or not value:
            raise UsageError(f"{where}: expected key=value pairs separated by commas, got {item.strip()!r}")
        if key not in SPEC_KEYS:
            raise UsageError(f"{where}: unknown key {key!r}; keys: {', '.join(SPEC_KEYS)}")
        if key in values:
            raise UsageError(f"{where}: key {key!r} given twice")
        values[key] = value
    if "f" not in values:
        raise UsageError(f"{where}: missing f (the swing frequency in Hz), e.g. f=2")
    kw: dict[str, object] = {}
    for key, value in values.items():
        if key in ("name", "role"):
            kw[key] = value
            continue
        try:
            kw[key] = float(value)
        except ValueError:
            raise UsageError(f"{where}: {key} must be a number, got {value!r}") from None
    kw.setdefault("name", f"f{_positive(f'{where}: f', kw['f']):.2f}")
    return Spec(**kw)  # type: ignore[arg-type]


def paper_preset() -> list[Spec]:
    """The paper's data set (MODEL.md Sec. 5), with headings spread around the circle.

    Nine straight identification runs ``f1.00`` ... ``f3.00`` (f = 1 + 0.25 k Hz,
    a = 0.085 m, heading k * 40 degrees for k = 0..8, so that a pool current is met from
    nine directions and shows as a heading-dependent drift), and two validation runs:
    ``turn`` (2 Hz, 0.085 m, b = 0.47 rad, heading 0) and ``f5.00a9`` (5 Hz, 0.09 m).

    Returns
    -------
    list of Spec
        In that order; durations are left to the set (None).
    """
    runs = [Spec(f"f{1 + 0.25 * k:.2f}", 1 + 0.25 * k, heading=math.radians(40.0 * k)) for k in range(9)]
    runs.append(Spec("turn", 2.0, b=0.47, role="validate"))
    runs.append(Spec("f5.00a9", 5.0, a=0.09, role="validate"))
    return runs


PRESETS = {"paper": paper_preset}


# --------------------------------------------------------------------------- checks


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


def _check_out(out: Path, files: list[str], force: bool) -> None:
    """Refuse before any work when ``out`` cannot take the set."""
    parent = out.parent if str(out.parent) else Path(".")
    if out.exists() and not out.is_dir():
        raise UsageError(f"output {out} exists and is not a folder")
    if not parent.is_dir():
        raise UsageError(f"output {out}: folder {parent} does not exist")
    target = out if out.is_dir() else parent
    if not os.access(target, os.W_OK) or not os.access(parent, os.W_OK):
        raise UsageError(f"output {out} is not writable")
    if out.is_dir() and not force:
        # The manifest first: it is what --force is about; then any file we would clobber.
        for name in (MANIFEST, TRUTH, *files):
            if (out / name).exists():
                raise UsageError(f"output {out / name} exists; pass --force to overwrite it")


# --------------------------------------------------------------------------- writing


def _toml_value(v: object) -> str:
    if isinstance(v, str):
        return json.dumps(v)  # a JSON string is a valid TOML basic string
    if isinstance(v, list | tuple):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    return repr(float(v))  # repr round-trips the float exactly, so the reader gets our value


def manifest_text(name: str, runs: list[Spec], rate: float, marker: tuple[float, float], cpg: dict[str, float]) -> str:
    """``dataset.toml`` for ``runs``: DATA.md keys only, the truth stays in synth.json.

    Parameters
    ----------
    name : str
        The data set's name.
    runs : list of Spec
        The experiments, in order; each file is ``<name>.csv``.
    rate : float
        Output sample rate [Hz] (informative in DATA.md).
    marker : tuple of float
        The tracked point in the head frame [m].
    cpg : dict of str to float
        CPG parameters of Table I overridden for the whole set (known to the experimenter).

    Returns
    -------
    str
    """
    lines = [
        f"# Synthetic data written by werofi_cg.synth; the true parameters are in {TRUTH}.",
        f"name = {_toml_value(name)}",
        "",
        "[defaults]",
        f"marker = {_toml_value(marker)}",
        f"sample_rate_hz = {_toml_value(rate)}",
    ]
    lines += [f"{k} = {_toml_value(v)}" for k, v in cpg.items()]
    for s in runs:
        lines += [
            "",
            "[[experiment]]",
            f"name = {_toml_value(s.name)}",
            f"file = {_toml_value(s.name + '.csv')}",
            f"frequency_hz = {_toml_value(s.f)}",
            f"role = {_toml_value(s.role)}",
            f"amplitude_m = {_toml_value(s.a)}",
            f"bias_rad = {_toml_value(s.b)}",
            f"heading0_rad = {_toml_value(s.heading)}",
        ]
    return "\n".join(lines) + "\n"


def _time_format(rate: float) -> str:
    # %.4f is exact for every rate dividing 10 kHz (all usual camera rates); otherwise
    # its rounding would jitter the steps and make the speed estimator resample.
    ratio = 1e4 / rate
    return TIME_FMT if abs(ratio - round(ratio)) < 1e-9 else "%.9f"


def track_csv(
    swim: Swim, noise_xy: np.ndarray, rate: float, speed: bool = False, reels: np.ndarray | None = None
) -> str:
    """One experiment's CSV: t, x, y (+ noise), optionally speed and A1, A2.

    Parameters
    ----------
    swim : Swim
        The simulated swim, at the output rate.
    noise_xy : numpy.ndarray
        (n, 2) position noise [m] added to x and y.
    rate : float
        Output rate [Hz]; picks the time format.
    speed : bool
        Also write the model's exact (noise-free) marker speed.
    reels : numpy.ndarray or None
        (n, 2) reel angles A1, A2 [rad] to write.

    Returns
    -------
    str
    """
    cols = [swim.t, swim.x + noise_xy[:, 0], swim.y + noise_xy[:, 1]]
    names, fmt = ["t", "x", "y"], [_time_format(rate), POSITION_FMT, POSITION_FMT]
    if speed:
        cols.append(swim.speed)
        names.append("speed")
        fmt.append(VALUE_FMT)
    if reels is not None:
        cols += [reels[:, 0], reels[:, 1]]
        names += ["A1", "A2"]
        fmt += [VALUE_FMT, VALUE_FMT]
    buf = io.StringIO()
    np.savetxt(buf, np.column_stack(cols), delimiter=",", header=",".join(names), comments="", fmt=fmt)
    return buf.getvalue()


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
    return shlex.join(args)


def _move_in(tmp: Path, out: Path, files: list[str]) -> None:
    """Move the finished files from ``tmp`` into ``out``; the manifest last, so it never names a missing CSV."""
    if not out.exists():
        try:
            os.rename(tmp, out)  # one atomic step when the folder is new
            return
        except OSError:
            pass  # created meanwhile: move file by file below
    out.mkdir(exist_ok=True)
    for name in [*files, TRUTH, MANIFEST]:
        os.replace(tmp / name, out / name)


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
        Overwrite an existing data set in ``out``; without it, refuse.
    name : str or None
        The data set's name; default the folder's name.
    command : str or None
        Command line recorded in synth.json; default an equivalent ``python -m
        werofi_cg.synth`` call.

    Returns
    -------
    Path
        ``out``.

    Raises
    ------
    UsageError
        Bad settings, or ``out`` not writable or already holding a set; nothing is written.
    SimulationError
        A run blew up (step too coarse); nothing is written.
    """
    out = Path(out)
    params = {} if params is None else {str(k): v for k, v in params.items()}
    noise = _finite("noise", noise)
    if noise < 0:
        raise UsageError(f"noise must be >= 0 (a standard deviation in metres), got {noise:g}")
    if isinstance(seed, bool) or not isinstance(seed, int | np.integer) or seed < 0:
        raise UsageError(f"seed must be a non-negative integer, got {seed!r}")
    rate = _positive("rate", rate)
    duration = _positive("duration", duration)
    step = _positive("step", step)
    name = (out.resolve().name or "synthetic") if name is None else name
    if not isinstance(name, str) or not name.strip():
        raise UsageError(f"data set name must be a non-empty string, got {name!r}")
    runs = _check_experiments(paper_preset() if experiments is None else list(experiments), duration, rate)
    for s in runs:
        if step > s.duration:
            raise UsageError(f"experiment {s.name}: step {step:g} s must not exceed its duration {s.duration:g} s")
    model = compiled()
    p_shared = _check_params(model, params)
    files = [f"{s.name}.csv" for s in runs]
    _check_out(out, files, force)

    shared = model.as_dict(p_shared)
    marker = (shared["marker_x"], shared["marker_y"])
    cpg = {k: shared[k] for k in CPG_KEYS if k in params}
    rng = np.random.default_rng(int(seed))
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
        texts[file] = track_csv(swim, noise_xy, rate, speed=speed_column, reels=reel)
        records.append({**asdict(s), "file": file, "samples": len(swim.t), "parameters": model.as_dict(swim.p)})

    if command is None:
        command = _equivalent_command(out, runs, params, noise, int(seed), rate, step, speed_column, reels, name)
    truth = {
        "generator": "werofi_cg.synth",
        "command": command,
        "model_c_sha256": model.manifest.get("c_sha256"),
        "name": name,
        "noise_m": noise,
        "seed": int(seed),
        "rate_hz": rate,
        "step_s": step,
        "duration_s": duration,
        "speed_column": bool(speed_column),
        "reels": bool(reels),
        "noise_draw": "numpy.random.default_rng(seed).normal(0, noise_m, size=(samples, 2)) per experiment "
        "in order; column 0 added to x, column 1 to y",
        "marker": list(marker),
        "set": {k: float(v) for k, v in params.items()},
        "parameters": shared,
        "parameters_note": "shared by all runs; nu1, nu2, gamma1, gamma2, b1, b2 come from each run's f, a, b: "
        "experiments[i].parameters is the exact vector of run i",
        "experiments": records,
    }
    texts[TRUTH] = json.dumps(truth, indent=2) + "\n"
    texts[MANIFEST] = manifest_text(name, runs, rate, marker, cpg)

    parent = out.parent if str(out.parent) else Path(".")
    tmp = Path(tempfile.mkdtemp(dir=parent, prefix=f".{out.name}.synth-"))
    try:
        for file, text in texts.items():
            (tmp / file).write_text(text, encoding="utf-8")
            os.chmod(tmp / file, 0o644)
        os.chmod(tmp, 0o755)  # mkdtemp makes it private; the data set is not
        try:
            # The set must pass the reader it is made for; check before it becomes visible.
            load_dataset(tmp, require_identify=False)
        except DataError as exc:
            raise UsageError(
                f"the generated set does not pass load_dataset: {str(exc).replace(str(tmp), str(out))}"
            ) from None
        _move_in(tmp, out, files)
    finally:
        if tmp.exists():
            shutil.rmtree(tmp, ignore_errors=True)
    return out
