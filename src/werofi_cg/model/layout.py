"""What a generated model says about its fish: coordinates, joint inputs, passive joints, servos, limits.

The manifest's ``fish`` block (written by ``python -m codegen`` from the fish's description
file, docs/fishes.md) names everything the runtime must not assume: the generalized
coordinates q (WE-Rofi's X, Y, Theta, Phi; a serial fish without passive joints has only
X, Y, Theta), the joint inputs (``shape``'s ``beta`` rows), the passive joints and the input
whose half is each one's rest angle, and the servos in the order of the ``servo`` function's
rows, with their drives and limits. A manifest from before fish files (an older cache) is
WE-Rofi's, and is read as such.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np

from werofi_cg.model.chunks import over_states
from werofi_cg.model.compiled import CompiledModel

#: WE-Rofi as its manifests said it before they had a fish block.
_WEROFI = {
    "name": "WE-Rofi",
    "coordinates": ["X", "Y", "Theta", "Phi"],
    "inputs": ["beta1", "beta2"],
    "passive": [{"coordinate": "Phi", "rest": "beta2"}],
    "servos": [
        {"name": f"servo{i}", "drive": {"kind": "cpg", "oscillator": i, "gain": None}, "moves": "wire"}
        | {"torque_limit": 1.0, "power_limit": 12.0, "speed_limit": None, "angle_limit": None}
        for i in (1, 2)
    ],
    "amplitude_scale": "cpg",
}


@dataclass(frozen=True)
class ServoInfo:
    """One servo: its drive ("cpg", "sine", "hold"), the oscillator and gain of a CPG drive, its limits."""

    name: str
    drive: str
    oscillator: int | None
    gain: str | None
    moves: str  # "wire" or "joint"
    torque_limit: float  # N m
    power_limit: float  # W, electrical
    speed_limit: float | None  # rad/s
    angle_limit: float | None  # rad

    @property
    def swings(self) -> bool:
        """Whether it moves (a held servo carries a torque and does no work)."""
        return self.drive != "hold"


@dataclass(frozen=True)
class FishLayout:
    """The fish of a generated model (see the module docstring)."""

    name: str
    coordinates: tuple[str, ...]
    inputs: tuple[str, ...]
    passive: tuple[tuple[str, str | None], ...]  # (coordinate, input whose half is its rest angle, or None)
    servos: tuple[ServoInfo, ...]
    amplitude_scale: str  # "cpg" or the drive gain a tail-tip amplitude scales
    body_length: float  # m

    @property
    def rates(self) -> tuple[str, ...]:
        return tuple(f"d{c}" for c in self.coordinates)


@functools.cache
def fish_layout(model: CompiledModel) -> FishLayout:
    """The fish of ``model``'s manifest (cached per model)."""
    fish = model.manifest.get("fish", _WEROFI)
    servos = tuple(
        ServoInfo(
            name=row["name"],
            drive=row["drive"]["kind"],
            oscillator=row["drive"].get("oscillator"),
            gain=row["drive"].get("gain"),
            moves=row["moves"],
            torque_limit=float(row["torque_limit"]),
            power_limit=float(row["power_limit"]),
            speed_limit=None if row["speed_limit"] is None else float(row["speed_limit"]),
            angle_limit=None if row["angle_limit"] is None else float(row["angle_limit"]),
        )
        for row in fish["servos"]
    )
    return FishLayout(
        name=str(fish["name"]),
        coordinates=tuple(fish["coordinates"]),
        inputs=tuple(fish["inputs"]),
        passive=tuple((row["coordinate"], row["rest"]) for row in fish["passive"]),
        servos=servos,
        amplitude_scale=str(fish["amplitude_scale"]),
        body_length=model.body_length,
    )


def at_rest(model: CompiledModel, states: np.ndarray, p: np.ndarray) -> np.ndarray:
    """``states`` (n, nx) with every passive joint at its rest angle (half its arc's input, or 0); a copy."""
    layout = fish_layout(model)
    out = np.array(np.atleast_2d(states), dtype=float)
    if not layout.passive:
        return out
    beta = np.atleast_2d(over_states(model, "shape", out, p)["beta"].reshape(out.shape[0], -1))
    for coordinate, rest in layout.passive:
        column = model.state_index(coordinate)
        out[:, column] = 0.0 if rest is None else beta[:, layout.inputs.index(rest)] / 2
    return out


def tip_amplitude(model: CompiledModel, states: np.ndarray, p: np.ndarray) -> float:
    """Half the lateral (head-frame Y) excursion of the tail tip over ``states``, passive joints at rest [m].

    The definition of "amplitude" for every fish (docs/fishes.md, Amplitude): the kinematic
    tail-tip amplitude of the commanded shape, the same for a wire-driven and a serial fish.
    Pass the states of one whole steady cycle, sampled finely (the extremes are taken from them).
    """
    tip = over_states(model, "shape", at_rest(model, states, p), p)["tip"]
    y = tip[:, 1]
    return float((y.max() - y.min()) / 2) if y.size else math.nan


__all__ = ["FishLayout", "ServoInfo", "at_rest", "fish_layout", "tip_amplitude"]
