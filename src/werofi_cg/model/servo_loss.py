"""A servo's electrical power from its mechanical power: a loss model linear in its unknowns.

Per servo i, with tau_i the reel torque and P_i = tau_i dA_i/dt the mechanical power
(model/servo.py):

    P_el,i = P0_i + c_cu,i tau_i^2 + max(P_i, 0) / eta_i + regen_i min(P_i, 0)

- P0 [W]: no-load power (electronics, the motor's idle current);
- c_cu [W / (N m)^2]: copper loss, R I^2 with the motor current proportional to torque;
- eta: the efficiency of motor and gearbox while the servo drives the reel (P > 0);
- regen: the share of back-driven power (P < 0, the water or the spine drives the reel)
  that comes back to the supply. A hobby servo's H-bridge brakes a back-driven motor: the
  power it takes is burnt in the windings and gearbox, not returned, and the supply still
  pays P0 and the braking current's c_cu tau^2, so regen = 0 is expected. A drive that
  regenerates has regen up to eta (1 without losses).

It is linear in (P0, c_cu, 1 / eta, regen), so fitting it to measured P1, P2 columns is a
regression on the columns 1, tau^2, max(P, 0), min(P, 0) (identify/servo_loss.py).
The two servos have their own parameters: they carry different loads (servo 2 is
back-driven through the spine for much of a cycle) and need not be the same model.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from werofi_cg.errors import UsageError
from werofi_cg.keyvalues import key_values
from werofi_cg.numbers import parse_number

#: The parameters per servo, in the order of the regression's coefficients.
NAMES = ("P0", "c_cu", "eta", "regen")
#: What the servos would draw with no loss at all (electrical = mechanical).
LOSSLESS = {"P0": 0.0, "c_cu": 0.0, "eta": 1.0, "regen": 1.0}
#: A hobby servo's typical values, the default of synth's --servo-loss.
TYPICAL = {"P0": 0.5, "c_cu": 2.0, "eta": 0.6, "regen": 0.0}


@dataclass(frozen=True)
class ServoLoss:
    """The loss model's parameters, (servo 1, servo 2) each."""

    P0: tuple[float, float]  # noqa: N815 - the usual symbol
    c_cu: tuple[float, float]
    eta: tuple[float, float]
    regen: tuple[float, float]

    def electrical(self, tau: np.ndarray, power: np.ndarray) -> np.ndarray:
        """Electrical power (n, 2) [W] from reel torques and mechanical powers, each (n, 2)."""
        out = np.empty_like(np.asarray(power, dtype=float))
        for i in range(2):
            coef = np.array([self.P0[i], self.c_cu[i], 1.0 / self.eta[i], self.regen[i]])
            out[:, i] = regressors(tau[:, i], power[:, i]) @ coef
        return out

    def as_dict(self) -> dict[str, float]:
        """``{"P0_1": ..., "P0_2": ..., "c_cu_1": ...}``."""
        return {f"{n}_{i + 1}": float(getattr(self, n)[i]) for n in NAMES for i in range(2)}


def regressors(tau: np.ndarray, power: np.ndarray) -> np.ndarray:
    """The columns (n, 4) the electrical power is linear in: 1, tau^2, max(P, 0), min(P, 0)."""
    tau, power = np.asarray(tau, dtype=float), np.asarray(power, dtype=float)
    return np.column_stack([np.ones_like(tau), tau**2, np.maximum(power, 0.0), np.minimum(power, 0.0)])


def _value(where: str, key: str, text: str) -> float:
    return parse_number(text, f"{where}: {key}")


def _known_key(key: str) -> bool:
    """A loss key of --servo-loss: noise, or a NAMES entry, for both servos or with _1/_2 for one."""
    return key == "noise" or (key[:-2] if key[-2:] in ("_1", "_2") else key) in NAMES


def parse_loss(text: str, option: str = "--servo-loss") -> tuple[ServoLoss, float]:
    """A loss model and the power noise [W] from ``key=value,...`` (e.g. ``P0=0.5,c_cu=2,eta=0.6,noise=0.02``).

    Keys: P0, c_cu, eta, regen for both servos, or with ``_1``/``_2`` for one (the latter
    win); ``noise``, the std of iid Gaussian noise on P1 and P2. Unset keys take TYPICAL
    (noise 0). Raises UsageError naming the option for an unknown key, a repeated key, a
    value that is not a finite number, eta outside (0, 1], c_cu or noise below 0.
    """
    where = f"{option} {text!r}"
    keys = ", ".join([*NAMES, "noise"]) + " (P0_1, P0_2, ... for one servo)"
    given = {key: _value(where, key, value) for key, value in key_values(text, where, _known_key, keys).items()}
    noise = given.pop("noise", 0.0)
    if noise < 0:
        raise UsageError(f"{where}: noise must be >= 0 (a standard deviation in W), got {noise:g}")
    values = {}
    for name in NAMES:
        pair = tuple(given.get(f"{name}_{i}", given.get(name, TYPICAL[name])) for i in (1, 2))
        if name == "eta" and not all(0 < v <= 1 for v in pair):
            raise UsageError(f"{where}: eta must be in (0, 1] (an efficiency), got {pair[0]:g}, {pair[1]:g}")
        if name == "c_cu" and min(pair) < 0:
            raise UsageError(f"{where}: c_cu must be >= 0 (a copper loss), got {pair[0]:g}, {pair[1]:g}")
        values[name] = pair
    return ServoLoss(**values), noise


__all__ = ["LOSSLESS", "NAMES", "TYPICAL", "ServoLoss", "parse_loss", "regressors"]
