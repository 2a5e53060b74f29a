"""A serial multi-joint fish from the same generator: physics checks of its generated model.

1. The motion and the joints' inverse-dynamics torques of the RobotShark-like fish against an
   independent numerical Lagrangian of the same chain (tests/reference_serial.py), at random
   states with every effect on.
2. In vacuum, a chain of servo joints only (tests/fishes/eel.toml, sine-driven) is a
   free-floating body: its linear and angular momentum stay what they were, to the
   integrator's accuracy (falling about 16-fold when the step is halved).
3. Energy: in vacuum the servos' work equals the change of kinetic energy at every time;
   over steady cycles in water the servos' total mean power equals the power the water
   takes (drag, lateral added mass and every other effect).
4. Two fishes in one process: simulated interleaved, each gives the bits it gives alone.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import reference_serial as ref
from conftest import call

from werofi_cg.model.fishes import load_fish
from werofi_cg.model.servo import evaluate
from werofi_cg.model.simulation import experiment_params, initial_state, integrate

ROOT = Path(__file__).resolve().parents[1]
EEL = ROOT / "tests" / "fishes" / "eel.toml"
RS_FRICTION = ("c_f0", "c_f12", "c_f12", "c_f12", "c_f3")
RS_DRAG = ("c_d0", "c_d12", "c_d12", "c_d12", "c_d3")
RS_HYDRO = ("c_m", "c_f0", "c_f12", "c_f3", "c_d0", "c_d12", "c_d3")


@pytest.fixture(scope="module")
def shark():
    return load_fish("robotshark", quiet=True)


@pytest.fixture(scope="module")
def eel():
    return load_fish(EEL, quiet=True)


def shark_angles(p: dict[str, float]):
    """RobotShark's servo angles from the CPG: k A_1 on the first joint, k A_2 on the last, the middle held."""

    def angles(z: np.ndarray, pp: dict[str, float]) -> np.ndarray:
        a1, a2 = ref.reels(z, pp)
        zero = np.zeros_like(a1)
        return np.stack([pp["k_servo"] * a1, zero, zero, pp["k_servo"] * a2], axis=-1)

    return angles


def random_state(rng: np.random.Generator) -> np.ndarray:
    """A moving fish and its CPG mid-swing: X, Y, Theta, their rates, xi, chi, dchi."""
    return np.concatenate(
        [
            rng.uniform(-1, 1, 2),
            rng.uniform(-np.pi, np.pi, 1),
            rng.uniform(-0.3, 0.3, 2),
            rng.uniform(-1, 1, 1),
            rng.uniform(0, 2 * np.pi, 2),
            rng.uniform(0.1, 0.9, 2),
            rng.uniform(-1, 1, 2),
        ]
    )


def random_params(rng: np.random.Generator, model) -> dict[str, float]:
    """Hydrodynamics inside the identification bounds, every effect on, a turning CPG."""
    p = {n: rng.uniform(0.05, 1.0) if n.startswith("c_f") else rng.uniform(0.05, 5.0) for n in RS_HYDRO}
    p |= {"c_n": rng.uniform(0, 3), "c_r": rng.uniform(0, 0.1), "c_my": rng.uniform(0, 2), "d": rng.uniform(0, 0.05)}
    p |= {"u_cx": rng.uniform(-0.2, 0.2), "u_cy": rng.uniform(-0.2, 0.2), "tau_s": rng.uniform(0, 0.05)}
    p |= {"nu1": 1.7, "nu2": 1.7, "b1": 0.2, "b2": 0.2, "k_servo": rng.uniform(0.2, 0.6)}
    return p


@pytest.mark.parametrize("seed", range(5))
def test_motion_and_joint_torques_match_a_numerical_lagrangian(shark, seed):
    rng = np.random.default_rng(900 + seed)
    given = random_params(rng, shark)
    p = shark.params(**given)
    full = shark.as_dict(p)
    chain = ref.from_manifest(shark.manifest, RS_FRICTION, RS_DRAG)
    x = random_state(rng)
    want = ref.xdot(chain, x, full, shark_angles(full))
    got = call(shark, "ode", x, p)[0]
    np.testing.assert_allclose(got[3:6], want[3:6], rtol=1e-8, atol=1e-9 * np.abs(want[3:6]).max())
    q, tau, power = call(shark, "servo", x, p)[:3]
    joints = ref.joints(chain, x, full, shark_angles(full))
    scale = np.abs(joints["Q"]).max()
    np.testing.assert_allclose(q, joints["Q"], rtol=1e-8, atol=1e-9 * scale)
    np.testing.assert_allclose(tau, joints["Q"], rtol=1e-8, atol=1e-9 * scale)  # a servo joint's torque is its Q
    np.testing.assert_allclose(power, joints["P"], rtol=1e-8, atol=1e-9 * np.abs(joints["P"]).max())
    assert power[1] == 0.0 and power[2] == 0.0  # the held servos carry torque and do no work
    assert abs(tau[1]) > 1e-6 * scale


def vacuum(model) -> dict[str, float]:
    return {n: 0.0 for n, info in model.param_info.items() if info.group == "hydro"}


def moving_start(model, p: np.ndarray) -> np.ndarray:
    """At rest but for a push: a drift and a spin, so both momenta are far from zero."""
    x0 = initial_state(model, p)
    x0[model.state_index("dX")], x0[model.state_index("dY")], x0[model.state_index("dTheta")] = 0.3, -0.2, 1.5
    return x0


def momentum_drift(model, p: np.ndarray, step: float, duration: float) -> tuple[float, float]:
    """Largest change of |P| and of H over a swim, each relative to its value at the start."""
    n = int(round(duration / step))
    states = integrate(model, moving_start(model, p), p, step, n)
    lin, ang = evaluate_momentum(model, states, p)
    dp = np.max(np.linalg.norm(lin - lin[0], axis=1)) / np.linalg.norm(lin[0])
    dh = np.max(np.abs(ang - ang[0])) / abs(ang[0])
    return float(dp), float(dh)


def evaluate_momentum(model, states: np.ndarray, p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    out = model.function("momentum").map(states.shape[0])(states.T, p)
    return np.asarray(out[0]).T, np.asarray(out[1]).ravel()


def test_a_servo_chain_in_vacuum_conserves_linear_and_angular_momentum(eel):
    p = experiment_params(eel, 2.0, None, 0.0, **vacuum(eel))
    fine = momentum_drift(eel, p, 1 / 1000, 3.0)  # six tail beats, each 500 steps
    coarse = momentum_drift(eel, p, 1 / 500, 3.0)
    assert max(fine) < 1e-8, fine
    # The remainder is RK4's O(h^4): it falls about 16-fold when the step is halved.
    for c, f in zip(coarse, fine):
        assert 8 < c / f < 32, (c, f)


def test_a_servo_chain_in_water_does_not_conserve_momentum(eel):
    # The same check must be able to fail: with drag the push decays.
    p = experiment_params(eel, 2.0, None, 0.0)
    assert min(momentum_drift(eel, p, 1 / 2000, 3.0)) > 1e-2


def simpson_cumulative(y: np.ndarray, h: float) -> np.ndarray:
    """Integral of y from the first sample to every even sample, composite Simpson (O(h^4))."""
    return np.concatenate([[0.0], np.cumsum(h / 3 * (y[0:-2:2] + 4 * y[1:-1:2] + y[2::2]))])


def work_minus_energy(model, p: np.ndarray, step: float, duration: float) -> tuple[np.ndarray, float]:
    """|servo work - kinetic energy change| at every second step, and the largest kinetic energy."""
    n = int(round(duration / step))
    states = integrate(model, initial_state(model, p), p, step, n)
    out = evaluate(model, states, p)
    work = simpson_cumulative(out["P"].sum(axis=1), step)
    kinetic = np.asarray(model.function("energy").map(len(states[::2]))(states[::2].T, p)[0]).ravel()
    return np.abs(work - (kinetic - kinetic[0])), float(kinetic.max())


@pytest.mark.parametrize("fish", ["shark", "eel"])
def test_in_vacuum_the_servos_work_is_the_energy_change(fish, request):
    model = request.getfixturevalue(fish)
    p = experiment_params(model, 2.0, 0.085 if fish == "shark" else None, 0.2, **vacuum(model))
    err, scale = work_minus_energy(model, p, 1 / 4000, 3.0)
    assert scale > 1e-3  # J: the swim moves real energy
    assert np.all(err <= 1e-8 * scale), np.max(err) / scale
    coarse, _ = work_minus_energy(model, p, 1 / 2000, 3.0)
    assert np.max(coarse) > 8 * np.max(err)


def test_over_steady_cycles_the_servos_mean_power_is_the_waters(shark):
    typical = {n: info.typical for n, info in shark.param_info.items() if info.group == "effect"}
    typical |= {"c_my": 0.8}  # lateral added mass strongly on: it is not a kinetic energy, it dissipates
    p = experiment_params(shark, 2.0, 0.085, 0.0, k_servo=0.31, **typical)
    step = 1 / 300
    n = int(round(60.0 / step))
    states = integrate(shark, initial_state(shark, p), p, step, n)
    t = step * np.arange(n + 1)
    out = evaluate(shark, states, p)
    xi1 = states[:, shark.state_index("xi1")]
    t_a, t_b = np.interp(xi1[-1] - 2 * np.pi * 10, xi1, t), t[-1]

    def mean(y: np.ndarray) -> float:
        cum = np.concatenate([[0.0], np.cumsum(np.diff(t) * (y[1:] + y[:-1]) / 2)])
        return float(np.diff(np.interp([t_a, t_b], t, cum))[0] / (t_b - t_a))

    servo, water = mean(out["P"].sum(axis=1)), mean(out["P_water"])
    assert water > 0
    assert servo == pytest.approx(water, rel=1e-3)
    # Without the lateral added mass in the water's power the balance would be off: it is counted.
    p0 = p.copy()
    p0[shark.index("c_my")] = 0.0
    assert abs(mean(evaluate(shark, states, p0)["P_water"]) - water) > 1e-2 * water


SWIM = """
import sys, numpy as np
from werofi_cg import simulate
from werofi_cg.model.fishes import load_fish
out = {}
for name in sys.argv[2].split(","):
    m = None if name == "werofi" else load_fish(name, quiet=True)
    gain = {"k_servo": 0.31} if m else {}
    s = simulate(frequency=1.5, amplitude=0.085, duration=4.0, step=1 / 300, model=m, **gain)
    key = name if name not in out else name + "_again"
    out[key] = np.concatenate([s.states.ravel(), s.servo.P.ravel(), s.servo.tau.ravel()])
np.savez(sys.argv[1], **out)
"""


def test_two_fishes_interleaved_in_one_process_give_what_each_gives_alone(tmp_path):
    runs = {"both": "werofi,robotshark,werofi,robotshark", "we": "werofi", "rs": "robotshark"}
    for label, names in runs.items():
        subprocess.run([sys.executable, "-c", SWIM, str(tmp_path / f"{label}.npz"), names], cwd=ROOT, check=True)
    both, we, rs = (np.load(tmp_path / f"{k}.npz") for k in runs)
    for name, alone in (("werofi", we), ("robotshark", rs)):
        np.testing.assert_array_equal(both[name], alone[name])
        np.testing.assert_array_equal(both[f"{name}_again"], alone[name])
    assert both["werofi"].shape != both["robotshark"].shape  # two different fish, not one twice
