"""Body points from the compiled model (codegen/frames.py, werofi_cg.model.points).

The tail tip's world position against the chain of joints of docs/model.md (Bodies),
written here in numpy from the state and the parameters alone; a head point against the
compiled marker; the sensitivities against central differences of the whole chain
(initial_state, the simulation, the points), the wire gains included.
"""

import numpy as np
import pytest

from werofi_cg.model.points import BodyPoint, link_names, point_sensitivities, point_tracks, rigid_links
from werofi_cg.model.simulation import experiment_params, initial_state
from werofi_cg.model.start_sensitivity import start_sensitivity

H = 1 / 300
N_STEPS = 600  # 2 s of a turn from rest
L0, LH1, LH2, L3 = 0.2630, 0.0800, 0.0800, 0.1355
TIP = BodyPoint("tail_tip", 3, (L3, 0.0))
HEAD = BodyPoint("head_spot", 0, (0.2, 0.03))
FIN = BodyPoint("fin_spot", 3, (0.05, -0.01))
ANCHOR = (0.4, -0.2)


def case(model, k1=1.3, k2=1.1):
    extra = {"k1": k1, "k2": k2, "c_d0": 1.5, "tau_s": 0.0}
    p = experiment_params(model, 2.0, 0.085, 0.4, None, **extra)
    return p, initial_state(model, p, heading=0.7, marker=ANCHOR)


def sinc(x):
    return np.sinc(x / np.pi)


def chain_of_joints(model, states, p):
    """P_0 .. P_4 and theta_0 .. theta_3 from (X, Y, Theta, Phi) and the CPG state (docs/model.md, Bodies)."""
    idx = {n: model.state_index(n) for n in ("X", "Y", "Theta", "Phi", "xi1", "xi2", "chi1", "chi2")}
    k1, k2, b1, b2 = (p[model.index(n)] for n in ("k1", "k2", "b1", "b2"))
    a1 = states[:, idx["chi1"]] * np.cos(states[:, idx["xi1"]]) + b1
    a2 = states[:, idx["chi2"]] * np.cos(states[:, idx["xi2"]]) + b2
    beta1 = k1 * a1
    beta2 = k2 * a2 - beta1
    th0 = states[:, idx["Theta"]]
    th1 = th0 + beta1 / 2
    th2 = th1 + (beta1 + beta2) / 2
    th3 = th2 + states[:, idx["Phi"]]

    def e(a):
        return np.stack([np.cos(a), np.sin(a)], axis=1)

    p0 = states[:, [idx["X"], idx["Y"]]]
    p1 = p0 + L0 * e(th0)
    p2 = p1 + (LH1 * sinc(beta1 / 2))[:, None] * e(th1)
    p3 = p2 + (LH2 * sinc(beta2 / 2))[:, None] * e(th2)
    p4 = p3 + L3 * e(th3)
    return (p0, p1, p2, p3, p4), (th0, th1, th2, th3)


@pytest.fixture(scope="module")
def swim(model):
    p, x0 = case(model)
    states = np.vstack([x0, model.simulate_steps(x0, p, H, N_STEPS)[0]])
    return p, states


def test_the_manifest_names_the_rigid_links(model):
    assert rigid_links(model) == (0, 3)
    assert link_names(model) == ("L0", "L1", "L2", "L3")


def test_tail_tip_is_the_end_of_the_chain_of_joints(model, swim):
    p, states = swim
    joints, angles = chain_of_joints(model, states, p)
    got = point_tracks(model, states, p, [TIP, HEAD, FIN])
    np.testing.assert_allclose(got[:, 0], joints[4], atol=1e-12)
    # Rigid points: on the head from O_0 along theta_0, on the fin from P_3 along theta_3.
    for k, (pt, start, th) in enumerate([(HEAD, joints[0], angles[0]), (FIN, joints[3], angles[3])], start=1):
        c, s = np.cos(th), np.sin(th)
        world = start + np.stack([c * pt.at[0] - s * pt.at[1], s * pt.at[0] + c * pt.at[1]], axis=1)
        np.testing.assert_allclose(got[:, k], world, atol=1e-12)
    # The tail swings: the tip leaves the head's axis by centimetres, so the check is not vacuous.
    lateral = (joints[4] - joints[0]) @ np.array([0.0, 1.0])
    assert np.ptp(lateral) > 0.05


def test_a_head_point_is_where_the_compiled_marker_puts_it(model, swim):
    p, states = swim
    q = p.copy()
    q[model.index("marker_x")], q[model.index("marker_y")] = HEAD.at
    marker = model.function("marker").map(states.shape[0])(states.T, q)[0]
    np.testing.assert_allclose(point_tracks(model, states, p, [HEAD])[:, 0], np.asarray(marker).T, atol=1e-12)


def test_a_point_on_a_bending_link_is_refused(model, swim):
    p, states = swim
    with pytest.raises(ValueError, match="link 1 is not rigid"):
        point_tracks(model, states[:3], p, [BodyPoint("spine", 1, (0.04, 0.0))])


def directions(model, names):
    dp = np.zeros((len(model.sens_parameters), model.sens_directions))
    for j, name in enumerate(names):
        dp[model.sens_parameters.index(model.index(name)), j] = 1.0
    return dp


def central(f, p, i, step):
    """Central difference in p[i], Richardson-extrapolated."""

    def d(e):
        hi, lo = p.copy(), p.copy()
        hi[i] += e
        lo[i] -= e
        return (f(hi) - f(lo)) / (2 * e)

    return (4 * d(step / 2) - d(step)) / 3


def test_point_sensitivities_match_central_differences(model):
    names = ("k1", "k2", "marker_x", "marker_y", "c_d0", "K_s", "c_d3", "c_m")
    p, x0 = case(model)
    dp = directions(model, names)
    s0 = start_sensitivity(model, x0, p, dp, anchored=True)
    traj, sens, failed = model.simulate_sens(x0, p, dp, H, N_STEPS, with_start=True, s0=s0)
    assert failed == 0
    points = [TIP, HEAD, FIN]
    pos, dpos = point_sensitivities(model, traj, sens, p, dp, points)
    np.testing.assert_allclose(pos, point_tracks(model, traj, p, points), atol=1e-14)

    def tracks(q):
        start = initial_state(model, q, heading=0.7, marker=ANCHOR)
        states = np.vstack([start, model.simulate_steps(start, q, H, N_STEPS)[0]])
        return point_tracks(model, states, q, points)

    for j, name in enumerate(names):
        fd = central(tracks, p, model.index(name), 1e-4)
        err = np.max(np.abs(dpos[..., j] - fd)) / np.max(np.abs(fd))
        assert err < 1e-6, f"{name}: relative error {err:.2e}"
    # The wire gain swings the tip about the head by centimetres per unit gain (the tip's amplitude
    # is nearly linear in k, docs/model.md, Actuation): what a tracked tip pins the gain with.
    relative = dpos[:, 0] - dpos[:, 1]
    assert np.max(np.abs(relative[:, :, 0] + relative[:, :, 1])) > 0.03


def test_the_c_loop_is_the_casadi_frames_function(model, swim):
    from werofi_cg.model.points import frames_sens

    p, states = swim
    k = model.sens_directions
    got = frames_sens(
        model, states, np.zeros((states.shape[0], model.sens_states, k)), p, np.zeros((len(model.sens_parameters), k))
    )
    origin, axis = model.function("frames").map(states.shape[0])(states.T, p)
    np.testing.assert_allclose(got["origin"].reshape(states.shape[0], -1), np.asarray(origin).T, atol=1e-13)
    np.testing.assert_allclose(got["axis"].reshape(states.shape[0], -1), np.asarray(axis).T, atol=1e-13)
    np.testing.assert_allclose(np.hypot(*np.moveaxis(got["axis"], -1, 0)), 1.0, atol=1e-13)  # unit axes
