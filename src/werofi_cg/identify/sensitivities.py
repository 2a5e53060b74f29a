"""Residuals of the fit and their Jacobians from the compiled loops, without CasADi's virtual machine.

One residual evaluation runs ``werofi_simulate`` once per experiment; one Jacobian runs
``werofi_simulate_sens`` once per experiment and block of K directions (K = 8: the
paper's eight parameters in one pass), which integrates the state and its
sensitivities together, each stage's trigonometry and factorization shared by all K
directions (codegen/sensitivity.py). Both are exact: the Jacobian is the derivative of
the very simulation the residuals come from (its states are the same to the last bit).
The rest is linear and done here: states at the sample times by ``Setup.sample``, the
marker and its sensitivities at those states (``werofi_marker_sens``), then the speed
estimator (``Setup.velocity``), the same operators the CasADi route of problem.py uses.

Experiments (and direction blocks) run on a pool of THREADS threads: the C calls release
the GIL. The last residual and the last Jacobian are kept, so the solver, the intervals
and Ipopt's Jacobian asking again at the same theta cost nothing.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

import casadi as ca
import numpy as np

from werofi_cg.identify.runs import Setup
from werofi_cg.model.compiled import CompiledModel

SPEED_EPS = 1e-9  # m/s, as problem.SPEED_EPS: keeps d|v|/dv finite for a fish at rest
THREADS = 2  # the machines this runs on have two cores

_POOL: list[ThreadPoolExecutor] = []
_POOL_LOCK = threading.Lock()


def _pool() -> ThreadPoolExecutor:
    """One pool per process, made on first use (a pool per problem would leak threads)."""
    with _POOL_LOCK:
        if not _POOL:
            _POOL.append(ThreadPoolExecutor(THREADS, thread_name_prefix="werofi-sens"))
        return _POOL[0]


@dataclass(frozen=True)
class Evaluation:
    """Simulated speed (n,) and marker positions (n, 2) of every experiment; with their
    derivatives d/dtheta (n, n_theta) and (n, 2, n_theta) when a Jacobian was asked for."""

    v: list[np.ndarray]
    pos: list[np.ndarray]
    dv: list[np.ndarray] | None = None
    dpos: list[np.ndarray] | None = None


def supported(model: CompiledModel, names: list[str]) -> bool:
    """Whether the compiled sensitivities cover every parameter of ``names``."""
    return model.has_sensitivities and all(model.index(n) in model.sens_parameters for n in names)


def _estimated_speed(s: Setup, vx: np.ndarray, vy: np.ndarray) -> np.ndarray:
    """The speed the estimator would give, as camera noise biases it (runs.Setup.speed_noise_var)."""
    return np.sqrt(vx**2 + vy**2 + SPEED_EPS**2 + s.speed_noise_var)


class CompiledResiduals:
    """Simulated speeds and positions at the samples, and their derivatives, for theta.

    lambda = scale * theta sets p[index(names)] of every experiment; r = v_meas - v.
    """

    def __init__(self, model: CompiledModel, setups: list[Setup], names: list[str], scale: np.ndarray) -> None:
        if not supported(model, names):
            raise ValueError("the compiled model has no sensitivities for all of " + ", ".join(names))
        self.model, self.setups = model, setups
        self.idx = np.array([model.index(n) for n in names], dtype=int)
        self.scale = np.asarray(scale, dtype=float)
        k = model.sens_directions
        rows = [model.sens_parameters.index(i) for i in self.idx]
        # One dp/dtheta block per K directions: direction j of block b moves theta_{bK+j}.
        self.blocks: list[tuple[slice, np.ndarray]] = []
        for start in range(0, len(names), k):
            cols = range(start, min(start + k, len(names)))
            dp = np.zeros((len(model.sens_parameters), k))
            for j, c in enumerate(cols):
                dp[rows[c], j] = self.scale[c]
            self.blocks.append((slice(start, start + len(cols)), dp))
        self._lock = threading.Lock()
        self._last: dict[str, tuple[bytes, Evaluation]] = {}
        self.counts = {"residuals": 0, "jacobians": 0}  # evaluations run (cache hits not counted)
        self.seconds = {"residuals": 0.0, "jacobians": 0.0}  # and their wall time
        self.keep_alive: list[ca.Callback] = []  # Callbacks of MX graphs built on this evaluator

    def params(self, s: Setup, theta: np.ndarray) -> np.ndarray:
        p = s.p.copy()
        p[self.idx] = self.scale * np.asarray(theta, dtype=float).ravel()
        return p

    # ------------------------------------------------------------------ one experiment
    def _speed(self, s: Setup, pos: np.ndarray, speed: np.ndarray) -> np.ndarray:
        if s.velocity is None:
            return speed
        return _estimated_speed(s, s.velocity @ pos[:, 0], s.velocity @ pos[:, 1])

    def _simulate(self, s: Setup, theta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        p = self.params(s, theta)
        traj, failed = self.model.simulate_steps(s.x0, p, s.step, s.n_steps, with_start=True)
        if failed:  # NaN from the failed step on, as CasADi's mapaccum propagates it
            traj[failed:] = np.nan
        at = s.sample @ traj
        k = self.model.sens_directions
        m = self.model.marker_sens(at, np.zeros((at.shape[0], self.model.sens_states, k)), p, self.blocks[0][1])
        return self._speed(s, m["pos"], m["speed"]), m["pos"]

    def _sensitivities(self, s: Setup, theta: np.ndarray, dp: np.ndarray) -> dict[str, np.ndarray]:
        """Marker and its sensitivities at the samples for one direction block."""
        p = self.params(s, theta)
        traj, straj, failed = self.model.simulate_sens(s.x0, p, dp, s.step, s.n_steps, with_start=True)
        if failed:
            traj[failed:] = np.nan
            straj[failed:] = np.nan
        at = s.sample @ traj
        s_at = s.sample @ straj.reshape(s.n_steps + 1, -1)
        return self.model.marker_sens(at, s_at.reshape(at.shape[0], self.model.sens_states, -1), p, dp)

    def _jacobian_part(self, s: Setup, theta: np.ndarray, cols: slice, dp: np.ndarray) -> tuple:
        m = self._sensitivities(s, theta, dp)
        n_dir = cols.stop - cols.start
        dpos = m["dpos"][:, :, :n_dir]
        if s.velocity is None:
            return m["speed"], m["pos"], m["dspeed"][:, :n_dir], dpos
        vx, vy = s.velocity @ m["pos"][:, 0], s.velocity @ m["pos"][:, 1]
        v = _estimated_speed(s, vx, vy)
        dvx, dvy = s.velocity @ dpos[:, 0, :], s.velocity @ dpos[:, 1, :]
        return v, m["pos"], (vx[:, None] * dvx + vy[:, None] * dvy) / v[:, None], dpos

    # ------------------------------------------------------------------ all experiments
    def _cached(self, key: str, theta: np.ndarray) -> Evaluation | None:
        hit = self._last.get(key)
        return hit[1] if hit is not None and hit[0] == theta.tobytes() else None

    def evaluate(self, theta: np.ndarray) -> Evaluation:
        """Speeds and positions at ``theta`` (a Jacobian's, when one was taken there)."""
        theta = np.asarray(theta, dtype=float).ravel().copy()
        with self._lock:
            hit = self._cached("jacobian", theta) or self._cached("residuals", theta)
            if hit is not None:
                return hit
            self.counts["residuals"] += 1
            start = time.perf_counter()
            order = sorted(range(len(self.setups)), key=lambda e: -self.setups[e].n_steps)  # longest first
            done = dict(zip(order, _pool().map(lambda e: self._simulate(self.setups[e], theta), order)))
            ev = Evaluation([done[e][0] for e in range(len(order))], [done[e][1] for e in range(len(order))])
            self._last["residuals"] = (theta.tobytes(), ev)
            self.seconds["residuals"] += time.perf_counter() - start
            return ev

    def simulate(self, setups: list[Setup], theta: np.ndarray) -> list[tuple[np.ndarray, np.ndarray]]:
        """Speed (n,) and marker positions (n, 2) of any experiments (validation runs too) at ``theta``."""
        theta = np.asarray(theta, dtype=float).ravel().copy()
        return list(_pool().map(lambda s: self._simulate(s, theta), setups))

    def jacobian(self, theta: np.ndarray) -> Evaluation:
        """Speeds, positions and their derivatives at ``theta``."""
        theta = np.asarray(theta, dtype=float).ravel().copy()
        with self._lock:
            hit = self._cached("jacobian", theta)
            if hit is not None:
                return hit
            self.counts["jacobians"] += 1
            start = time.perf_counter()
            tasks = [(e, b) for e in range(len(self.setups)) for b in range(len(self.blocks))]
            tasks.sort(key=lambda eb: -self.setups[eb[0]].n_steps)  # longest first: the pool ends together
            parts = dict(
                zip(
                    tasks,
                    _pool().map(lambda eb: self._jacobian_part(self.setups[eb[0]], theta, *self.blocks[eb[1]]), tasks),
                )
            )
            v, pos, dv, dpos = [], [], [], []
            for e in range(len(self.setups)):
                blocks = [parts[(e, b)] for b in range(len(self.blocks))]
                v.append(blocks[0][0])
                pos.append(blocks[0][1])
                dv.append(np.hstack([blk[2] for blk in blocks]))
                dpos.append(np.concatenate([blk[3] for blk in blocks], axis=2))
            ev = Evaluation(v, pos, dv, dpos)
            self._last["jacobian"] = (theta.tobytes(), ev)
            self.seconds["jacobians"] += time.perf_counter() - start
            return ev

    def forget(self) -> None:
        """Drop the kept evaluations (the bench times evaluations, not cache hits)."""
        with self._lock:
            self._last.clear()


class NumpyFunction(ca.Callback):
    """theta (n,) -> y (m,) as a CasADi Function, for MX graphs (Ipopt's NLP): ``value`` evaluates,
    ``jacobian`` (theta -> dy/dtheta, (m, n)) is what CasADi's AD of the graph calls."""

    def __init__(self, name: str, n: int, m: int, value: Callable, jacobian: Callable | None = None) -> None:
        ca.Callback.__init__(self)
        self.n, self.m, self.value, self.jac = n, m, value, jacobian
        self._jac_fn: ca.Callback | None = None
        self.construct(name, {"enable_fd": False})

    def get_n_in(self) -> int:
        return 1

    def get_n_out(self) -> int:
        return 1

    def get_sparsity_in(self, i: int) -> ca.Sparsity:
        return ca.Sparsity.dense(self.n, 1)

    def get_sparsity_out(self, i: int) -> ca.Sparsity:
        return ca.Sparsity.dense(self.m, 1)

    def eval(self, arg: list) -> list:
        return [ca.DM(self.value(np.asarray(arg[0]).ravel()))]

    def has_jacobian(self) -> bool:
        return self.jac is not None

    def get_jacobian(self, name: str, inames: list, onames: list, opts: dict) -> ca.Function:
        self._jac_fn = _JacobianFunction(name, self.n, self.m, self.jac)  # kept: CasADi holds no reference
        return self._jac_fn


class _JacobianFunction(ca.Callback):
    """(theta, y) -> dy/dtheta, the Jacobian CasADi asks a NumpyFunction for."""

    def __init__(self, name: str, n: int, m: int, jacobian: Callable) -> None:
        ca.Callback.__init__(self)
        self.n, self.m, self.jac = n, m, jacobian
        self.construct(name, {"enable_fd": False})

    def get_n_in(self) -> int:
        return 2

    def get_n_out(self) -> int:
        return 1

    def get_sparsity_in(self, i: int) -> ca.Sparsity:
        return ca.Sparsity.dense(self.n, 1) if i == 0 else ca.Sparsity.dense(self.m, 1)

    def get_sparsity_out(self, i: int) -> ca.Sparsity:
        return ca.Sparsity.dense(self.m, self.n)

    def eval(self, arg: list) -> list:
        return [ca.DM(self.jac(np.asarray(arg[0]).ravel()))]
