"""Independent numerical-Lagrangian reference model of the WE-Rofi robot fish.

This is a test oracle for the generated model.  It shares no code and no
derivation with the generator: the only hand-written physics are the link
positions and angles of MODEL.md Sec. 1, the energies T and V, and the
applied forces.  Every derivative is taken numerically:

* velocities are exact directional derivatives of the positions by the
  complex step, so T(s, ds) is exactly quadratic in ds;
* generalized momenta dT/d(dq) are central differences in ds (exact for a
  quadratic, whatever the step);
* derivatives in the coordinates s = (X, Y, Theta, Phi, beta1, beta2) are
  central differences with one Richardson extrapolation (error O(h^4));
* beta-dot and beta-ddot are derivatives along the CPG flow (complex step
  for the first, Richardson central difference for the second).

Added mass makes the generalized forces depend on the unknown accelerations;
the residual of Lagrange's equations is affine in ddq, so it is evaluated at
ddq = 0 and at the four unit vectors and the resulting 4x4 system is solved.

``wires`` (MODEL.md Sec. 6) takes beta as two more coordinates of the same
Lagrangian, with the spine's energy 1/2 (EI_i / lh_i) beta_i^2 added to V, and
returns what the wires must supply, d/dt dL/d(dbeta) - dL/dbeta - Q_beta, along
the motion that ``xdot`` gives; the PF damper's moment is reacted on the end
tangent of arc 2 (angle theta_2 + beta_2/2), where the fin spring sits.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

STATE = ("X", "Y", "Theta", "Phi", "dX", "dY", "dTheta", "dPhi", "xi1", "xi2", "chi1", "chi2", "dchi1", "dchi2")
PARAMS = (
    "c_m",
    "c_f0",
    "c_f12",
    "c_f3",
    "c_d0",
    "c_d12",
    "c_d3",
    "K_s",
    "c_s",
    "u_cx",
    "u_cy",
    "c_r",
    "c_my",
    "d",
    "c_n",
    "nu1",
    "nu2",
    "delta12",
    "delta21",
    "mu12",
    "mu21",
    "gamma1",
    "gamma2",
    "alpha",
    "b1",
    "b2",
    "k1",
    "k2",
    "marker_x",
    "marker_y",
    "EI_1",
    "EI_2",
    "tau_s",
)

DEFAULTS: dict[str, float] = {
    # Table III identified values.
    "c_m": 0.0100,
    "c_f0": 0.0123,
    "c_f12": 0.5949,
    "c_f3": 1.0000,
    "c_d0": 2.1413,
    "c_d12": 10.00,
    "c_d3": 0.7232,
    "K_s": 1.5867,
    # Sec. 7 effects, all off.
    "c_s": 0.0,
    "u_cx": 0.0,
    "u_cy": 0.0,
    "c_r": 0.0,
    "c_my": 0.0,
    "d": 0.0,
    "c_n": 0.0,
    # Table I CPG at f = 2 Hz, amplitude 8.5 cm, straight swimming.
    "nu1": 2.0,
    "nu2": 2.0,
    "delta12": -0.41,
    "delta21": 0.64,
    "mu12": 1.76,
    "mu21": 1.06,
    "gamma1": 0.66,
    "gamma2": 0.57,
    "alpha": 20.0,
    "b1": 0.0,
    "b2": 0.0,
    "k1": 0.67,
    "k2": 0.67,
    # Marker at the head CM.
    "marker_x": 0.1315,
    "marker_y": 0.0,
    # Spine bending stiffness, MODEL.md Sec. 6 (assumed).
    "EI_1": 0.05,
    "EI_2": 0.05,
    # servo_bandwidth, off.
    "tau_s": 0.0,
}

RHO = 1000.0
MASS = np.array([2.2842, 0.0750, 0.0393, 0.0615])
ARC = np.array([0.2630, 0.0800, 0.0800, 0.1355])  # l0, lh1, lh2, l3
WIDTH = np.array([0.0900, 0.0640, 0.0420, 0.0320])
# Constant yaw inertia from the arc lengths (MODEL.md fixes this, not chords).
INERTIA = MASS * (ARC**2 + WIDTH**2) / 12.0
S_X = np.array([117.00, 53.76, 22.68, 12.80]) * 1e-4  # cm^2 -> m^2
S_Y = np.array([342.00, 67.20, 43.20, 53.40]) * 1e-4
LC0, LC3 = 0.1315, 0.0677

# Complex step: no subtractive cancellation, so any tiny step is exact.
H_CS = 1e-30
# Central-difference step in units of the (inf-norm) normalised direction;
# with Richardson the truncation error is ~h^4 ~ 1e-11 and rounding
# ~1e-16/h ~ 1e-13 (see the accuracy study in the report).
H_FD = 2e-3
# Unit ds directions of the four generalized coordinates within s.
_EQ = np.eye(6)[:4]


def _params(p: dict[str, float]) -> dict[str, float]:
    """Fill missing parameters from DEFAULTS and reject unknown names."""
    unknown = set(p) - set(PARAMS)
    if unknown:  # a misspelt effect name would otherwise be silently off
        raise KeyError(f"unknown parameters: {sorted(unknown)}")
    return {**DEFAULTS, **p}


def _sinc(u: np.ndarray) -> np.ndarray:
    """Return sin(u)/u (1 at u = 0), accurate for complex steps near u = 0."""
    # np.sinc is finite at 0, but for complex steps sin(u)/u cancels
    # catastrophically in its imaginary part when 0 < |u| << 1 (derivative
    # error ~1e-16/|u|), so use the Taylor series there (error < 3e-18).
    small = np.abs(u.real) < 0.1
    u2 = u * u
    series = 1.0 - u2 / 6 * (1.0 - u2 / 20 * (1.0 - u2 / 42 * (1.0 - u2 / 72)))
    safe = np.where(small, 1.0, u)
    return np.where(small, series, np.sin(safe) / safe)


def _pose(s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Return CM positions (..., 4, 2) and link angles (..., 4) of s (..., 6).

    Parameters
    ----------
    s : np.ndarray
        Extended coordinates (X, Y, Theta, Phi, beta1, beta2), real or complex.

    Returns
    -------
    tuple[np.ndarray, np.ndarray]
        World CM positions r_i and link angles theta_i.
    """
    x, y, th0, phi, b1, b2 = np.moveaxis(s, -1, 0)
    l1 = ARC[1] * _sinc(b1 / 2.0)
    l2 = ARC[2] * _sinc(b2 / 2.0)
    th1 = th0 + b1 / 2.0
    th2 = th1 + (b1 + b2) / 2.0
    th3 = th2 + phi
    th = np.stack([th0, th1, th2, th3], axis=-1)
    e = np.stack([np.cos(th), np.sin(th)], axis=-1)
    p0 = np.stack([x, y], axis=-1)
    p1 = p0 + ARC[0] * e[..., 0, :]
    p2 = p1 + l1[..., None] * e[..., 1, :]
    p3 = p2 + l2[..., None] * e[..., 2, :]
    r = np.stack(
        [
            p0 + LC0 * e[..., 0, :],
            p1 + 0.5 * l1[..., None] * e[..., 1, :],
            p2 + 0.5 * l2[..., None] * e[..., 2, :],
            p3 + LC3 * e[..., 3, :],
        ],
        axis=-2,
    )
    return r, th


def _vel(s: np.ndarray, w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Return d(r_i) (..., 4, 2), d(theta_i) (..., 4) of s along w (complex step)."""
    r, th = _pose(s + 1j * H_CS * w)
    return r.imag / H_CS, th.imag / H_CS


def _kinetic(s: np.ndarray, ds: np.ndarray) -> np.ndarray:
    """Kinetic energy with physical masses, MODEL.md Sec. 3."""
    v, om = _vel(s, ds)
    return 0.5 * np.sum(MASS * np.sum(v**2, axis=-1) + INERTIA * om**2, axis=-1)


def _lagrangian(s: np.ndarray, ds: np.ndarray, k_s: float) -> np.ndarray:
    """L = T - V with V = K_s/2 (Phi - beta2/2)^2."""
    return _kinetic(s, ds) - 0.5 * k_s * (s[..., 3] - 0.5 * s[..., 5]) ** 2


def _momenta(s: np.ndarray, ds: np.ndarray) -> np.ndarray:
    """dT/d(dq) (..., 4); unit-step central difference is exact for quadratic T."""
    s, ds = s[..., None, :], ds[..., None, :]
    return 0.5 * (_kinetic(s, ds + _EQ) - _kinetic(s, ds - _EQ))


def _along(f: Callable[[np.ndarray], np.ndarray], s: np.ndarray, u: np.ndarray) -> np.ndarray:
    """d/dt f(s + t u) at t = 0 by Richardson-extrapolated central differences.

    Parameters
    ----------
    f : callable
        Maps points (4, ..., 6) to values (4, ...); evaluated once, batched.
    s : np.ndarray
        Base point (6,).
    u : np.ndarray
        Directions (..., 6).

    Returns
    -------
    np.ndarray
        The directional derivatives, shape (...).
    """
    # Normalise so the step is H_FD in the largest component whatever the
    # physical size of u (velocities here range from 0 to tens of rad/s).
    scale = np.max(np.abs(u), axis=-1, keepdims=True)
    scale = np.where(scale > 0.0, scale, 1.0)
    t = H_FD * np.array([1.0, -1.0, 0.5, -0.5]).reshape((4,) + (1,) * u.ndim)
    vals = f(s + t * (u / scale))
    d_h = (vals[0] - vals[1]) / (2.0 * H_FD)
    d_h2 = (vals[2] - vals[3]) / H_FD
    extra = (1,) * (vals.ndim - 1 - (u.ndim - 1))
    return (4.0 * d_h2 - d_h) / 3.0 * scale.reshape(scale.shape[:-1] + extra)


def _cpg_rhs(z: np.ndarray, p: dict[str, float]) -> np.ndarray:
    """CPG right-hand side (MODEL.md Sec. 2), z = (xi1, xi2, chi1, chi2, dchi1, dchi2)."""
    xi1, xi2, c1, c2, dc1, dc2 = np.moveaxis(z, -1, 0)
    a = p["alpha"]
    # Coupling weighted by the oscillator's own amplitude chi_i, as written.
    dxi1 = 2 * np.pi * p["nu1"] + c1 * p["delta12"] * np.sin(xi2 - xi1 - p["mu12"])
    dxi2 = 2 * np.pi * p["nu2"] + c2 * p["delta21"] * np.sin(xi1 - xi2 - p["mu21"])
    ddc1 = a * (a / 4 * (p["gamma1"] - c1) - dc1)
    ddc2 = a * (a / 4 * (p["gamma2"] - c2) - dc2)
    return np.stack([dxi1, dxi2, dc1, dc2, ddc1, ddc2], axis=-1)


def _beta(z: np.ndarray, p: dict[str, float]) -> np.ndarray:
    """Bending angles (beta1, beta2) from the CPG state, incl. servo_delay and servo_bandwidth.

    The bandwidth's first-order lag in steady oscillation: the oscillation scaled by
    1/|1 + j w tau_s| and delayed by arg(1 + j w tau_s), w = 2 pi nu, the bias unchanged.
    """
    xi1, xi2, c1, c2 = np.moveaxis(z, -1, 0)[:4]
    reel = []
    for xi, c, nu, b in ((xi1, c1, p["nu1"], p["b1"]), (xi2, c2, p["nu2"], p["b2"])):
        lag = 1 + 1j * 2 * np.pi * nu * p["tau_s"]
        reel.append(c / abs(lag) * np.cos(xi - 2 * np.pi * nu * p["d"] - np.angle(lag)) + b)
    b1 = p["k1"] * reel[0]
    return np.stack([b1, p["k2"] * reel[1] - b1], axis=-1)


def _beta_rates(z: np.ndarray, p: dict[str, float]) -> tuple[np.ndarray, ...]:
    """Beta and its first two time derivatives along the autonomous CPG flow."""

    def rate(zz: np.ndarray) -> np.ndarray:
        # d/dt beta = grad(beta) . f, exact by the complex step.
        return _beta(zz + 1j * H_CS * _cpg_rhs(zz, p), p).imag / H_CS

    f0 = _cpg_rhs(z, p)
    return _beta(z, p), rate(z), _along(rate, z, f0)


def _split(x: np.ndarray, p: dict[str, float]) -> tuple[np.ndarray, ...]:
    """Build extended s, ds and ddbeta from the 14-state (beta from the CPG)."""
    x = np.asarray(x, dtype=float)
    beta, dbeta, ddbeta = _beta_rates(x[8:14], p)
    return (np.concatenate([x[0:4], beta]), np.concatenate([x[4:8], dbeta]), ddbeta)


def xdot(x: np.ndarray, p: dict[str, float]) -> np.ndarray:
    """State derivative of the WE-Rofi model (MODEL.md Sec. 1-4 and 7).

    Parameters
    ----------
    x : np.ndarray
        State (14,) in the order of STATE.
    p : dict[str, float]
        Parameters by name (PARAMS); missing ones are taken from DEFAULTS.

    Returns
    -------
    np.ndarray
        dx/dt (14,): [dq, ddq, dxi1, dxi2, dchi1, dchi2, ddchi1, ddchi2].
    """
    p = _params(p)
    x = np.asarray(x, dtype=float)
    s, ds, ddbeta = _split(x, p)
    k_s = p["K_s"]
    _, th = _pose(s)
    c, sn = np.cos(th), np.sin(th)
    v, _ = _vel(s, ds)
    jr, jth = _vel(s, _EQ)  # dr_i/dq_k (4, 4, 2), dtheta_i/dq_k (4, 4)

    # Velocity-dependent part of d/dt dL/d(dq): D_s p [ds].
    dp_s = _along(lambda pts: _momenta(pts, np.broadcast_to(ds, pts.shape)), s, ds)
    # dL/dq_k, k = X, Y, Theta, Phi.
    dl_q = _along(lambda pts: _lagrangian(pts, np.broadcast_to(ds, pts.shape), k_s), s, _EQ)
    # Velocity part of the CM accelerations, D_s v_i [ds] (4, 2).
    acc_v = _along(lambda pts: _vel(pts, np.broadcast_to(ds, pts.shape))[0], s, ds)

    # Drag (and fin AoA force) use the velocity relative to the water.
    rel = v - np.array([p["u_cx"], p["u_cy"]])
    vx = c * rel[:, 0] + sn * rel[:, 1]
    vy = -sn * rel[:, 0] + c * rel[:, 1]
    cf = np.array([p["c_f0"], p["c_f12"], p["c_f12"], p["c_f3"]])
    cd = np.array([p["c_d0"], p["c_d12"], p["c_d12"], p["c_d3"]])
    fx = -0.5 * cf * RHO * S_X * np.abs(vx) * vx
    fy = -0.5 * cd * RHO * S_Y * np.abs(vy) * vy
    fy[3] += -0.5 * p["c_n"] * RHO * S_Y[3] * np.hypot(vx[3], vy[3]) * vy[3]
    force = np.stack([c * fx - sn * fy, sn * fx + c * fy], axis=-1)
    # Moments: head yaw damping on L0; PF damping as an action-reaction pair
    # at J3 (+ on L3, - on L2), which virtual work maps onto Phi alone.
    tau = np.zeros(4)
    tau[0] = -p["c_r"] * abs(ds[2]) * ds[2]
    tau_pf = -p["c_s"] * (ds[3] - 0.5 * ds[5])
    tau[3] += tau_pf
    tau[2] -= tau_pf
    q_fixed = np.einsum("kid,id->k", jr, force) + jth @ tau

    # Candidate accelerations: ddq = 0 and the four unit vectors.
    ddq = np.vstack([np.zeros(4), np.eye(4)])
    dds = np.hstack([ddq, np.broadcast_to(ddbeta, (5, 2))])
    # D_ds p [dds]: exact with a unit step because p is linear in ds.
    dp_dt = dp_s + 0.5 * (_momenta(s, ds + dds) - _momenta(s, ds - dds))
    acc = acc_v + _vel(s, dds)[0]  # (5, 4, 2)
    normal = np.stack([-sn, c], axis=-1)  # lateral axis Y_i of C_i
    a_lat = np.sum(acc * normal, axis=-1)
    f_add = -p["c_m"] * MASS[:, None] * acc - p["c_my"] * (MASS * a_lat)[..., None] * normal
    q_add = np.einsum("kid,nid->nk", jr, f_add)
    resid = dp_dt - dl_q - q_fixed - q_add  # (5, 4), affine in ddq
    mass_matrix = (resid[1:] - resid[0]).T
    ddq_sol = np.linalg.solve(mass_matrix, -resid[0])
    return np.concatenate([x[4:8], ddq_sol, _cpg_rhs(x[8:14], p)])


def energies(x: np.ndarray, p: dict[str, float]) -> tuple[float, float]:
    """Kinetic (physical masses, no added mass) and spring potential energy.

    Parameters
    ----------
    x : np.ndarray
        State (14,).
    p : dict[str, float]
        Parameters by name.

    Returns
    -------
    tuple[float, float]
        T and V = K_s/2 (Phi - beta2/2)^2.
    """
    p = _params(p)
    s, ds, _ = _split(x, p)
    return float(_kinetic(s, ds)), float(0.5 * p["K_s"] * (s[3] - 0.5 * s[5]) ** 2)


def momentum(x: np.ndarray, p: dict[str, float]) -> tuple[np.ndarray, float]:
    """Total linear momentum and angular momentum about the system CM.

    Parameters
    ----------
    x : np.ndarray
        State (14,).
    p : dict[str, float]
        Parameters by name.

    Returns
    -------
    tuple[np.ndarray, float]
        Linear momentum (2,) and z angular momentum, physical masses only.
    """
    p = _params(p)
    s, ds, _ = _split(x, p)
    r, _ = _pose(s)
    v, om = _vel(s, ds)
    lin = MASS @ v
    rel = r - MASS @ r / MASS.sum()
    ang = np.sum(MASS * (rel[:, 0] * v[:, 1] - rel[:, 1] * v[:, 0]) + INERTIA * om)
    return lin, float(ang)


def marker(x: np.ndarray, p: dict[str, float]) -> tuple[np.ndarray, np.ndarray]:
    """World position and velocity of the marker fixed in the head frame C0.

    Parameters
    ----------
    x : np.ndarray
        State (14,).
    p : dict[str, float]
        Parameters by name; marker_x, marker_y are relative to O_0 in C0.

    Returns
    -------
    tuple[np.ndarray, np.ndarray]
        Position (2,) and velocity (2,).
    """
    p = _params(p)
    s, ds, _ = _split(x, p)
    m = np.array([p["marker_x"], p["marker_y"]])

    def pos(ss: np.ndarray) -> np.ndarray:
        c, sn = np.cos(ss[2]), np.sin(ss[2])
        return ss[:2] + np.array([c * m[0] - sn * m[1], sn * m[0] + c * m[1]])

    return pos(s), pos(s + 1j * H_CS * ds).imag / H_CS


def _potential(s: np.ndarray, p: dict[str, float]) -> np.ndarray:
    """Fin spring and spine: K_s/2 (Phi - beta2/2)^2 + sum EI_i/(2 lh_i) beta_i^2."""
    spine = 0.5 * (p["EI_1"] / ARC[1] * s[..., 4] ** 2 + p["EI_2"] / ARC[2] * s[..., 5] ** 2)
    return 0.5 * p["K_s"] * (s[..., 3] - 0.5 * s[..., 5]) ** 2 + spine


def _momenta6(s: np.ndarray, ds: np.ndarray) -> np.ndarray:
    """dT/d(ds) (..., 6) for all six coordinates, beta included (exact for quadratic T)."""
    s, ds = s[..., None, :], ds[..., None, :]
    return 0.5 * (_kinetic(s, ds + np.eye(6)) - _kinetic(s, ds - np.eye(6)))


def _applied6(s: np.ndarray, ds: np.ndarray, acc: np.ndarray, p: dict[str, float]) -> np.ndarray:
    """Generalized forces (6,) of every water load and effect at CM accelerations ``acc`` (4, 2)."""
    _, th = _pose(s)
    c, sn = np.cos(th), np.sin(th)
    v, _ = _vel(s, ds)
    jr, jth = _vel(s, np.eye(6))  # dr_i/ds_k (6, 4, 2), dtheta_i/ds_k (6, 4)
    rel = v - np.array([p["u_cx"], p["u_cy"]])
    vx, vy = c * rel[:, 0] + sn * rel[:, 1], -sn * rel[:, 0] + c * rel[:, 1]
    cf = np.array([p["c_f0"], p["c_f12"], p["c_f12"], p["c_f3"]])
    cd = np.array([p["c_d0"], p["c_d12"], p["c_d12"], p["c_d3"]])
    fx = -0.5 * cf * RHO * S_X * np.abs(vx) * vx
    fy = -0.5 * cd * RHO * S_Y * np.abs(vy) * vy
    fy[3] += -0.5 * p["c_n"] * RHO * S_Y[3] * np.hypot(vx[3], vy[3]) * vy[3]
    normal = np.stack([-sn, c], axis=-1)
    a_lat = np.sum(acc * normal, axis=-1)
    force = np.stack([c * fx - sn * fy, sn * fx + c * fy], axis=-1)
    force += -p["c_m"] * MASS[:, None] * acc - p["c_my"] * (MASS * a_lat)[:, None] * normal
    q = np.einsum("kid,id->k", jr, force)
    q += jth[:, 0] * (-p["c_r"] * abs(ds[2]) * ds[2])
    # PF damper: + on the fin, - on arc 2's end tangent theta_2 + beta_2/2.
    tangent = jth[:, 2] + 0.5 * np.eye(6)[5]
    q += (jth[:, 3] - tangent) * (-p["c_s"] * (ds[3] - 0.5 * ds[5]))
    return q


def wires(x: np.ndarray, p: dict[str, float]) -> dict[str, np.ndarray]:
    """What the wires supply along the motion: Q_beta (2), reel torques tau (2) and powers P (2).

    Parameters
    ----------
    x : np.ndarray
        State (14,).
    p : dict[str, float]
        Parameters by name.

    Returns
    -------
    dict[str, np.ndarray]
        ``Q_beta`` = d/dt dL/d(dbeta) - dL/dbeta - Q_beta^loads at the ddq of ``xdot``,
        ``tau`` = (k1 (Q1 - Q2), k2 Q2) and ``P`` = tau dA/dt.
    """
    p = _params(p)
    x = np.asarray(x, dtype=float)
    s, ds, ddbeta = _split(x, p)
    dds = np.concatenate([xdot(x, p)[4:8], ddbeta])
    dp_dt = _along(lambda pts: _momenta6(pts, np.broadcast_to(ds, pts.shape)), s, ds)
    dp_dt = dp_dt + 0.5 * (_momenta6(s, ds + dds) - _momenta6(s, ds - dds))
    lagr = lambda pts: _kinetic(pts, np.broadcast_to(ds, pts.shape)) - _potential(pts, p)  # noqa: E731
    dl_s = _along(lagr, s, np.eye(6))
    acc = _along(lambda pts: _vel(pts, np.broadcast_to(ds, pts.shape))[0], s, ds) + _vel(s, dds)[0]
    q_beta = (dp_dt - dl_s - _applied6(s, ds, acc, p))[4:6]
    tau = np.array([p["k1"] * (q_beta[0] - q_beta[1]), p["k2"] * q_beta[1]])
    d_reel = np.array([ds[4] / p["k1"], (ds[5] + ds[4]) / p["k2"]])  # from beta1 = k1 A1, beta2 = k2 A2 - beta1
    return {"Q_beta": q_beta, "tau": tau, "P": tau * d_reel}
