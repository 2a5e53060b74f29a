"""The compiled model: its layout, parameter table and CasADi functions.

Loads generated/manifest.json and the compiled library (built on first use),
and turns names into vectors: ``params(**overrides)`` validates names and
values against the manifest's table and returns the parameter vector ``p``.
"""

from __future__ import annotations

import ctypes
import functools
import math
import os
from dataclasses import dataclass
from pathlib import Path

import casadi as ca
import numpy as np

from werofi_cg.errors import UsageError
from werofi_cg.model import build


@dataclass(frozen=True)
class ParamInfo:
    """One row of the manifest's parameter table."""

    name: str
    unit: str
    default: float
    description: str
    group: str
    lower: float
    upper: float
    start: float | None
    minimum: float
    typical: float | None = None


def _num(v: object) -> float | None:
    return None if v is None else float(v)


class CompiledModel:
    """Layout, parameter table and compiled functions of one generated model."""

    def __init__(self, generated: Path | None = None) -> None:
        self.generated = Path(generated) if generated is not None else build.generated_dir()
        man = build.manifest(self.generated)
        self.manifest = man
        self.state_names: tuple[str, ...] = tuple(man["state"])
        self.param_info: dict[str, ParamInfo] = {
            row["name"]: ParamInfo(
                row["name"],
                row["unit"],
                float(row["default"]),
                row["description"],
                row["group"],
                _num(row["lower"]),
                _num(row["upper"]),
                _num(row["start"]),
                _num(row["minimum"]),
                _num(row.get("typical")),
            )
            for row in man["parameters"]
        }
        self.param_names: tuple[str, ...] = tuple(self.param_info)
        self.effects: dict[str, tuple[str, ...]] = {e["name"]: tuple(e["parameters"]) for e in man["effects"]}
        self.effect_reveal: dict[str, str] = {e["name"]: e.get("reveal", "") for e in man["effects"]}
        self.body_length: float = float(man["chain"]["body_length"])
        self.a_ref: float = float(man["amplitude"]["a_ref"])
        self.gamma_ref: tuple[float, float] = tuple(man["amplitude"]["gamma_ref"])
        self.library = build.library(self.generated)
        self._funcs: dict[str, ca.Function] = {}
        # Short name -> symbol in the runtime's library (a derivative under CasADi's name, build.py).
        self._symbols = {
            row["name"]: row.get("casadi_name", row.get("symbol", row["name"])) for row in man["functions"]
        }
        prefix = man.get("prefix", "werofi_")
        self._loops = {
            k: man.get("loops", {}).get(k, f"{prefix}{k}") for k in ("simulate", "simulate_sens", "marker_sens")
        }
        lib = ctypes.CDLL(str(self.library))
        self._simulate = getattr(lib, self._loops["simulate"])
        dptr = np.ctypeslib.ndpointer(dtype=np.float64, flags="C_CONTIGUOUS")
        self._simulate.argtypes = [dptr, dptr, ctypes.c_double, ctypes.c_long, dptr]
        self._simulate.restype = ctypes.c_int
        self._bind_sensitivities(lib, man.get("sensitivities"))

    def _bind_sensitivities(self, lib: ctypes.CDLL, sens: dict | None) -> None:
        """<prefix>simulate_sens and <prefix>marker_sens, when the generated code has them (manifest)."""
        self.sens_parameters: tuple[int, ...] = ()  # indices into p a sensitivity direction may move
        self.sens_states: int = 0  # x[:sens_states] carry sensitivities
        self.sens_directions: int = 0  # K, directions per pass
        if not sens or not hasattr(lib, self._loops["simulate_sens"]):
            return
        self.sens_parameters = tuple(self.index(n) for n in sens["parameters"])
        self.sens_states, self.sens_directions = len(sens["states"]), int(sens["directions"])
        dptr = np.ctypeslib.ndpointer(dtype=np.float64, flags="C_CONTIGUOUS")
        self._simulate_sens = getattr(lib, self._loops["simulate_sens"])
        self._simulate_sens.argtypes = [dptr, dptr, dptr, dptr, ctypes.c_double, ctypes.c_long, dptr, dptr]
        self._simulate_sens.restype = ctypes.c_int
        self._marker_sens = getattr(lib, self._loops["marker_sens"])
        self._marker_sens.argtypes = [ctypes.c_long, dptr, dptr, dptr, dptr, dptr, dptr, dptr, dptr, dptr, dptr]
        self._marker_sens.restype = None

    @property
    def has_sensitivities(self) -> bool:
        """Whether the compiled code integrates sensitivities (``simulate_sens``)."""
        return self.sens_directions > 0

    def simulate_sens(
        self,
        x0: np.ndarray,
        p: np.ndarray,
        dp: np.ndarray,
        step: float,
        n_steps: int,
        with_start: bool = False,
        s0: np.ndarray | None = None,
    ) -> tuple[np.ndarray, np.ndarray, int]:
        """States and sensitivities after steps 1..n_steps, from one C call (GIL released).

        ``dp`` (len(sens_parameters), K): d p[sens_parameters] / d theta for K directions
        theta. The state starts with sensitivity ``s0`` (sens_states, K), d x0 / d theta
        (``start_sensitivity``), or 0 when None. Returns the states (n_steps, nx),
        S = d x[:sens_states] / d theta (n_steps, sens_states, K) and 0 or the 1-based
        index of the first step that was not finite. The states equal ``simulate_steps``'s
        to the last bit. ``with_start``: steps 0..n_steps (x0 and S0 first), no copy.
        """
        k, ns = self.sens_directions, self.sens_states
        x0 = np.ascontiguousarray(x0, dtype=float)
        traj = np.zeros((n_steps + 1, len(self.state_names)))
        traj[0] = x0
        straj = np.zeros((n_steps + 1, ns, k))
        if s0 is not None:
            straj[0] = s0
        p, dp = np.ascontiguousarray(p, dtype=float), np.ascontiguousarray(dp, dtype=float)
        failed = self._simulate_sens(x0, straj[0].ravel(), p, dp, float(step), int(n_steps), traj[1:], straj[1:])
        if with_start:
            return traj, straj, int(failed)
        return traj[1:], straj[1:], int(failed)

    def marker_sens(self, xs: np.ndarray, ss: np.ndarray, p: np.ndarray, dp: np.ndarray) -> dict[str, np.ndarray]:
        """The marker at states ``xs`` (n, nx) with sensitivities ``ss`` (n, sens_states, K), one C call.

        Returns pos, vel (n, 2), speed (n,) and their sensitivities dpos, dvel (n, 2, K),
        dspeed (n, K); ``dp`` as in ``simulate_sens``.
        """
        n, k = xs.shape[0], self.sens_directions
        out = {"pos": np.zeros((n, 2)), "dpos": np.zeros((n, 2, k)), "vel": np.zeros((n, 2))}
        out |= {"dvel": np.zeros((n, 2, k)), "speed": np.zeros(n), "dspeed": np.zeros((n, k))}
        self._marker_sens(
            n,
            np.ascontiguousarray(xs, dtype=float),
            np.ascontiguousarray(ss, dtype=float),
            np.ascontiguousarray(p, dtype=float),
            np.ascontiguousarray(dp, dtype=float),
            *(out[key] for key in ("pos", "dpos", "vel", "dvel", "speed", "dspeed")),
        )
        return out

    def simulate_steps(
        self, x0: np.ndarray, p: np.ndarray, step: float, n_steps: int, with_start: bool = False
    ) -> tuple[np.ndarray, int]:
        """States after steps 1..n_steps, shape (n_steps, nx), from one C call.

        Also returns 0, or the 1-based index of the first step that was not finite.
        ctypes releases the GIL during the call, so threads simulate in parallel.
        ``with_start``: the states of steps 0..n_steps instead (row 0 is x0), without a copy.
        """
        x0 = np.ascontiguousarray(x0, dtype=float)
        full = np.zeros((n_steps + 1, len(self.state_names)))
        full[0] = x0
        failed = self._simulate(x0, np.ascontiguousarray(p, dtype=float), float(step), int(n_steps), full[1:])
        return (full if with_start else full[1:]), int(failed)

    def symbol(self, name: str) -> str:
        """The symbol of generated function ``name`` (the manifest's short name, e.g. ``rk4``) in the library."""
        try:
            return self._symbols[name]
        except KeyError:
            raise ValueError(f"{self.generated}: no generated function '{name}'") from None

    def function(self, name: str) -> ca.Function:
        """A compiled CasADi function by its short name (see generated/manifest.json), with its derivatives."""
        if name not in self._funcs:
            self._funcs[name] = ca.external(self.symbol(name), str(self.library))
        return self._funcs[name]

    def index(self, name: str) -> int:
        try:
            return self.param_names.index(name)
        except ValueError:
            raise UsageError(f"unknown parameter '{name}'; known: {', '.join(self.param_names)}") from None

    def defaults(self) -> dict[str, float]:
        return {n: info.default for n, info in self.param_info.items()}

    def params(self, **values: float) -> np.ndarray:
        """Parameter vector from the defaults and ``values`` by name, validated."""
        p = np.array([info.default for info in self.param_info.values()])
        for name, value in values.items():
            i = self.index(name)
            try:
                v = float(value)
            except (TypeError, ValueError):
                raise UsageError(f"parameter '{name}' must be a number, got {value!r}") from None
            info = self.param_info[name]
            if not math.isfinite(v):
                raise UsageError(f"parameter '{name}' must be finite, got {value!r}")
            if v < info.minimum:
                raise UsageError(f"parameter '{name}' must be >= {info.minimum:g} [{info.unit}], got {v:g}")
            p[i] = v
        return p

    def as_dict(self, p: np.ndarray) -> dict[str, float]:
        return dict(zip(self.param_names, (float(v) for v in p)))

    def state_index(self, name: str) -> int:
        """Index of a state by name (the manifest's state layout)."""
        return self.state_names.index(name)


_ACTIVE: list[Path] = []  # the model a command selected (``--effects``); empty: the library's


@functools.cache
def _load(generated: Path) -> CompiledModel:
    return CompiledModel(generated)


@functools.cache
def _resolved(generated: Path | None, environ_override: str | None) -> Path:
    # Looking the default folder up stats the file system: once per setting, not once per swim.
    return Path(generated if generated is not None else build.generated_dir()).resolve()


def compiled(generated: Path | None = None) -> CompiledModel:
    """The compiled model of ``generated`` (default: the one in use), loaded once per process."""
    if generated is None and _ACTIVE:
        generated = _ACTIVE[-1]
    return _load(_resolved(generated, os.environ.get("WEROFI_GENERATED")))


def use(generated: Path | None) -> None:
    """Make ``generated`` the model that ``compiled()`` returns from now on (None: the library's)."""
    _ACTIVE[:] = [Path(generated)] if generated is not None else []
