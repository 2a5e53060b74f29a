"""Independent numerical-Lagrangian reference of a planar serial chain of rigid links on servo joints.

A test oracle for the generated model of a serial multi-joint fish (fishes/robotshark.toml).
It shares no code and no derivation with the generator: the only hand-written physics are
the link positions and angles of a serial chain, the kinetic energy and the applied forces.
The approach of reference_lagrangian.py, for any number of links:

* the extended coordinates are s = (X, Y, Theta, theta_1 .. theta_m), theta_j the joint
  angles (link j relative to link j - 1); link angles th_i = Theta + sum_{j <= i} theta_j;
* velocities are exact directional derivatives of the positions by the complex step, so
  T(s, ds) is exactly quadratic in ds and dT/d(ds) is a unit central difference;
* derivatives in s are central differences with one Richardson extrapolation (O(h^4));
* the prescribed angles come from the CPG state (the fish's servo angles, given as a
  function), their rates along the CPG flow (complex step, then Richardson);
* added mass makes the generalized forces depend on the accelerations; the residual of
  Lagrange's equations is affine in ddq, evaluated at ddq = 0 and the three unit vectors.

``Chain`` holds the numbers (masses, lengths, CM offsets, inertias, areas, which coefficient
acts on each link); ``xdot`` the motion, ``joints`` what each joint must be given along it.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

RHO = 1000.0
H_CS = 1e-30
H_FD = 2e-3


@dataclass(frozen=True)
class Chain:
    """A serial chain's numbers: per link (head first) mass [kg], length [m], CM from its start [m],
    yaw inertia [kg m^2], areas S_x, S_y [m^2] and the names of its friction and drag coefficients."""

    mass: np.ndarray
    length: np.ndarray
    cm: np.ndarray
    inertia: np.ndarray
    s_x: np.ndarray
    s_y: np.ndarray
    friction: tuple[str, ...]
    drag: tuple[str, ...]
    marker: tuple[float, float] = (0.0, 0.0)

    @property
    def n(self) -> int:
        return len(self.mass)


def _pose(c: Chain, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """CM positions (..., n, 2) and link angles (..., n) of s (..., 3 + n - 1)."""
    th = s[..., 2:3] + np.concatenate([np.zeros(s.shape[:-1] + (1,)), np.cumsum(s[..., 3:], axis=-1)], axis=-1)
    e = np.stack([np.cos(th), np.sin(th)], axis=-1)
    joint = s[..., :2]
    r = []
    for i in range(c.n):
        r.append(joint + c.cm[i] * e[..., i, :])
        joint = joint + c.length[i] * e[..., i, :]
    return np.stack(r, axis=-2), th


def _vel(c: Chain, s: np.ndarray, w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    r, th = _pose(c, s + 1j * H_CS * w)
    return r.imag / H_CS, th.imag / H_CS


def _kinetic(c: Chain, s: np.ndarray, ds: np.ndarray) -> np.ndarray:
    v, om = _vel(c, s, ds)
    return 0.5 * np.sum(c.mass * np.sum(v**2, axis=-1) + c.inertia * om**2, axis=-1)


def _momenta(c: Chain, s: np.ndarray, ds: np.ndarray) -> np.ndarray:
    """dT/d(ds) (..., dim): a unit central difference, exact for the quadratic T."""
    eye = np.eye(s.shape[-1])
    s, ds = s[..., None, :], ds[..., None, :]
    return 0.5 * (_kinetic(c, s, ds + eye) - _kinetic(c, s, ds - eye))


def _along(f: Callable[[np.ndarray], np.ndarray], s: np.ndarray, u: np.ndarray) -> np.ndarray:
    """d/dt f(s + t u) at 0 by Richardson-extrapolated central differences (f batched over a leading axis)."""
    scale = np.max(np.abs(u), axis=-1, keepdims=True)
    scale = np.where(scale > 0.0, scale, 1.0)
    t = H_FD * np.array([1.0, -1.0, 0.5, -0.5]).reshape((4,) + (1,) * u.ndim)
    vals = f(s + t * (u / scale))
    d_h = (vals[0] - vals[1]) / (2.0 * H_FD)
    d_h2 = (vals[2] - vals[3]) / H_FD
    extra = (1,) * (vals.ndim - 1 - (u.ndim - 1))
    return (4.0 * d_h2 - d_h) / 3.0 * scale.reshape(scale.shape[:-1] + extra)


def cpg_rhs(z: np.ndarray, p: dict[str, float]) -> np.ndarray:
    """The two-oscillator CPG (paper Eq. 1), z = (xi1, xi2, chi1, chi2, dchi1, dchi2)."""
    xi1, xi2, c1, c2, dc1, dc2 = np.moveaxis(z, -1, 0)
    a = p["alpha"]
    dxi1 = 2 * np.pi * p["nu1"] + c1 * p["delta12"] * np.sin(xi2 - xi1 - p["mu12"])
    dxi2 = 2 * np.pi * p["nu2"] + c2 * p["delta21"] * np.sin(xi1 - xi2 - p["mu21"])
    return np.stack(
        [dxi1, dxi2, dc1, dc2, a * (a / 4 * (p["gamma1"] - c1) - dc1), a * (a / 4 * (p["gamma2"] - c2) - dc2)], -1
    )


def reels(z: np.ndarray, p: dict[str, float]) -> tuple[np.ndarray, np.ndarray]:
    """The CPG outputs as the servos follow them: servo_delay d and servo_bandwidth tau_s, the bias unchanged."""
    xi1, xi2, c1, c2 = np.moveaxis(z, -1, 0)[:4]
    out = []
    for xi, chi, nu, b in ((xi1, c1, p["nu1"], p["b1"]), (xi2, c2, p["nu2"], p["b2"])):
        lag = 1 + 1j * 2 * np.pi * nu * p["tau_s"]
        out.append(chi / abs(lag) * np.cos(xi - 2 * np.pi * nu * p["d"] - np.angle(lag)) + b)
    return out[0], out[1]


def _angles(angles: Callable, z: np.ndarray, p: dict[str, float]) -> tuple[np.ndarray, ...]:
    """The joint angles and their two time derivatives along the CPG flow."""

    def rate(zz: np.ndarray) -> np.ndarray:
        return angles(zz + 1j * H_CS * cpg_rhs(zz, p), p).imag / H_CS

    return angles(z, p), rate(z), _along(rate, z, cpg_rhs(z, p))


def _forces(c: Chain, s, ds, acc, p) -> np.ndarray:
    """Generalized forces on every coordinate of s of the water and the effects, at CM accelerations ``acc``."""
    _, th = _pose(c, s)
    cs, sn = np.cos(th), np.sin(th)
    v, _ = _vel(c, s, ds)
    jr, jth = _vel(c, s, np.eye(len(s)))
    rel = v - np.array([p["u_cx"], p["u_cy"]])
    vx, vy = cs * rel[:, 0] + sn * rel[:, 1], -sn * rel[:, 0] + cs * rel[:, 1]
    cf, cd = np.array([p[k] for k in c.friction]), np.array([p[k] for k in c.drag])
    fx = -0.5 * cf * RHO * c.s_x * np.abs(vx) * vx
    fy = -0.5 * cd * RHO * c.s_y * np.abs(vy) * vy
    fy[-1] += -0.5 * p["c_n"] * RHO * c.s_y[-1] * np.hypot(vx[-1], vy[-1]) * vy[-1]
    normal = np.stack([-sn, cs], axis=-1)
    a_lat = np.sum(acc * normal, axis=-1)
    force = np.stack([cs * fx - sn * fy, sn * fx + cs * fy], axis=-1)
    force = force - p["c_m"] * c.mass[:, None] * acc - p["c_my"] * (c.mass * a_lat)[:, None] * normal
    q = np.einsum("kid,id->k", jr, force)
    return q + jth[:, 0] * (-p["c_r"] * abs(ds[2]) * ds[2])


def _split(c: Chain, x: np.ndarray, p: dict, angles: Callable) -> tuple[np.ndarray, ...]:
    theta, dtheta, ddtheta = _angles(angles, x[6:12], p)
    return np.concatenate([x[0:3], theta]), np.concatenate([x[3:6], dtheta]), ddtheta


def _residual(c: Chain, s, ds, dds, p) -> np.ndarray:
    """d/dt dT/d(ds) - dT/ds - Q along (s, ds) at the accelerations dds, every coordinate of s."""
    dp = _along(lambda pts: _momenta(c, pts, np.broadcast_to(ds, pts.shape)), s, ds)
    dp = dp + 0.5 * (_momenta(c, s, ds + dds) - _momenta(c, s, ds - dds))
    dt_s = _along(lambda pts: _kinetic(c, pts, np.broadcast_to(ds, pts.shape)), s, np.eye(len(s)))
    acc = _along(lambda pts: _vel(c, pts, np.broadcast_to(ds, pts.shape))[0], s, ds) + _vel(c, s, dds)[0]
    return dp - dt_s - _forces(c, s, ds, acc, p)


def xdot(c: Chain, x: np.ndarray, p: dict[str, float], angles: Callable) -> np.ndarray:
    """The state derivative (X, Y, Theta, their rates, the CPG) of the chain with joint ``angles(z, p)``."""
    s, ds, ddtheta = _split(c, np.asarray(x, dtype=float), p, angles)
    base = _residual(c, s, ds, np.concatenate([np.zeros(3), ddtheta]), p)[:3]
    cols = [_residual(c, s, ds, np.concatenate([e, ddtheta]), p)[:3] - base for e in np.eye(3)]
    ddq = np.linalg.solve(np.array(cols).T, -base)
    return np.concatenate([x[3:6], ddq, cpg_rhs(x[6:12], p)])


def joints(c: Chain, x: np.ndarray, p: dict[str, float], angles: Callable) -> dict[str, np.ndarray]:
    """What each joint must be given along the motion: Q (its generalized force), and its power Q dtheta."""
    x = np.asarray(x, dtype=float)
    s, ds, ddtheta = _split(c, x, p, angles)
    dds = np.concatenate([xdot(c, x, p, angles)[3:6], ddtheta])
    q = _residual(c, s, ds, dds, p)[3:]
    return {"Q": q, "P": q * ds[3:]}


def momentum(c: Chain, x: np.ndarray, p: dict[str, float], angles: Callable) -> tuple[np.ndarray, float]:
    """Linear momentum and angular momentum about the system CM (physical masses)."""
    s, ds, _ = _split(c, np.asarray(x, dtype=float), p, angles)
    r, _ = _pose(c, s)
    v, om = _vel(c, s, ds)
    rel = r - c.mass @ r / c.mass.sum()
    return c.mass @ v, float(np.sum(c.mass * (rel[:, 0] * v[:, 1] - rel[:, 1] * v[:, 0]) + c.inertia * om))


def from_manifest(man: dict, friction: tuple[str, ...], drag: tuple[str, ...]) -> Chain:
    """The numbers of a generated model's chain (its manifest), with the coefficient names per link."""
    links = man["chain"]["links"]
    arr = lambda key: np.array([float(lk[key]) for lk in links])  # noqa: E731
    cm = np.array([lk["length"] / 2 if lk["cm"] is None else lk["cm"] for lk in links], dtype=float)
    return Chain(arr("mass"), arr("length"), cm, arr("yaw_inertia"), arr("area_x"), arr("area_y"), friction, drag)
