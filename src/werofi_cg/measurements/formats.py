"""The text a synthetic data set is written in: its dataset.toml and its track CSVs."""

from __future__ import annotations

import io
import json

import numpy as np

from werofi_cg.measurements.specs import Spec
from werofi_cg.model.simulation import Swim

POSITION_FMT = "%.6f"  # 1 micrometre, far below any camera's resolution
VALUE_FMT = "%.6f"  # speed [m/s], reel angles [rad] and servo powers [W]
TIME_FMT = "%.4f"
TRUTH = "synth.json"


def _toml_value(v: object) -> str:
    if isinstance(v, str):
        return json.dumps(v)  # a JSON string is a valid TOML basic string
    if isinstance(v, list | tuple):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    return repr(float(v))  # repr round-trips the float exactly, so the reader gets our value


def manifest_text(
    name: str, runs: list[Spec], rate: float, marker: tuple[float, float], cpg: dict[str, float], points: tuple = ()
) -> str:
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
    points : tuple of BodyPoint
        The extra tracked points (the ``[points]`` table), if any.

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
    if points:
        lines += ["", "[points]"]
        lines += [f"{p.name} = {{ link = {p.link}, at = {_toml_value(p.at)} }}" for p in points]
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
    swim: Swim,
    noise_xy: np.ndarray,
    rate: float,
    speed: bool = False,
    reels: np.ndarray | None = None,
    power: np.ndarray | None = None,
    points: dict[str, np.ndarray] | None = None,
) -> str:
    """One experiment's CSV: t, x, y (+ noise), optionally speed, A1, A2 and P1, P2.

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
    power : numpy.ndarray or None
        (n, 2) servo powers P1, P2 [W] to write.
    points : dict of str to numpy.ndarray or None
        (n, 2) world positions of extra points, written as ``<name>_x, <name>_y``.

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
    if power is not None:
        cols += [power[:, 0], power[:, 1]]
        names += ["P1", "P2"]
        fmt += [VALUE_FMT, VALUE_FMT]
    for name, xy in (points or {}).items():
        cols += [xy[:, 0], xy[:, 1]]
        names += [f"{name}_x", f"{name}_y"]
        fmt += [POSITION_FMT, POSITION_FMT]
    buf = io.StringIO()
    np.savetxt(buf, np.column_stack(cols), delimiter=",", header=",".join(names), comments="", fmt=fmt)
    return buf.getvalue()
