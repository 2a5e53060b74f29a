"""The C API of generated/werofi_api.h, called through ctypes: what it refuses, and that it is the runtime.

Built once per module as a shared library of generated/werofi.c (the project's flags) and
werofi_api.c (-Wall -Wextra -Werror). Its step, gait and reset must equal the Python
runtime's to the last bit; its handles must share nothing across threads.
"""

from __future__ import annotations

import ctypes
import json
import math
import threading

import numpy as np
import pytest
from cbuild import GENERATED, HAVE_CC, STRICT, casadi_object, gcc

from werofi_cg.model.servo import evaluate
from werofi_cg.model.simulation import experiment_params, initial_state, marker_track

pytestmark = pytest.mark.skipif(not HAVE_CC, reason="needs gcc")

MANIFEST = json.loads((GENERATED / "manifest.json").read_text())
OK, ERR_NULL, ERR_NAME, ERR_RANGE, ERR_DIVERGED = 0, -1, -2, -3, -4
D2 = ctypes.c_double * 2


@pytest.fixture(scope="module")
def api(tmp_path_factory) -> ctypes.CDLL:
    out = tmp_path_factory.mktemp("capi")
    gcc(*STRICT, "-fPIC", f"-I{GENERATED}", "-c", GENERATED / "werofi_api.c", "-o", out / "werofi_api.o")
    gcc("-shared", casadi_object(), out / "werofi_api.o", "-lm", "-o", out / "libwerofi_api.so")
    lib = ctypes.CDLL(str(out / "libwerofi_api.so"))
    vp, d, i, s = ctypes.c_void_p, ctypes.c_double, ctypes.c_int, ctypes.c_char_p
    dp = ctypes.POINTER(ctypes.c_double)
    for name, res, args in [
        ("model_new", vp, []),
        ("free", None, [vp]),
        ("set_param", i, [vp, s, d]),
        ("get_param", i, [vp, s, dp]),
        ("set_gait", i, [vp, d, d, d]),
        ("reset", i, [vp, d, d, d]),
        ("step", i, [vp, d]),
        ("marker", i, [vp, dp, dp]),
        ("servo", i, [vp, dp, dp]),
        ("get_state", i, [vp, dp]),
        ("set_state", i, [vp, dp]),
        ("derivatives", i, [vp, dp]),
        ("time", d, [vp]),
        ("param_index", i, [s]),
        ("param_name", s, [i]),
        ("param_unit", s, [i]),
        ("param_default", d, [i]),
        ("param_min", d, [i]),
        ("state_name", s, [i]),
        ("state_unit", s, [i]),
        ("params", dp, [vp]),
        ("strerror", s, [i]),
    ]:
        f = getattr(lib, f"werofi_{name}")
        f.restype, f.argtypes = res, args
    return lib


class Fish:
    """One handle of the C API, freed when the test ends."""

    def __init__(self, lib: ctypes.CDLL) -> None:
        self.lib, self.m = lib, lib.werofi_model_new()
        assert self.m

    def __getattr__(self, name):
        f = getattr(self.lib, f"werofi_{name}")
        return lambda *args: f(self.m, *args)

    def state(self) -> np.ndarray:
        x = (ctypes.c_double * len(MANIFEST["state"]))()
        assert self.get_state(x) == OK
        return np.array(x)

    def params_vector(self) -> np.ndarray:
        return np.ctypeslib.as_array(self.params(), shape=(len(MANIFEST["parameters"]),)).copy()


@pytest.fixture
def fish(api):
    f = Fish(api)
    yield f
    api.werofi_free(f.m)


def test_names_units_defaults_and_bounds_are_the_manifests(api):
    for i, row in enumerate(MANIFEST["parameters"]):
        assert api.werofi_param_name(i).decode() == row["name"]
        assert api.werofi_param_index(row["name"].encode()) == i
        assert api.werofi_param_unit(i).decode() == row["unit"]
        assert api.werofi_param_default(i) == row["default"]
        assert api.werofi_param_min(i) == float(row["minimum"])
    n = len(MANIFEST["parameters"])
    assert api.werofi_param_name(n) is None and api.werofi_param_name(-1) is None
    assert math.isnan(api.werofi_param_default(n))
    states = [(api.werofi_state_name(i).decode(), api.werofi_state_unit(i).decode()) for i in range(14)]
    assert states == list(zip(MANIFEST["state"], MANIFEST["state_units"]))
    assert dict(states)["X"] == "m" and dict(states)["dTheta"] == "rad/s" and dict(states)["dX"] == "m/s"
    header = (GENERATED / "werofi_api.h").read_text()
    assert f"#define WEROFI_N_PARAMS {n}" in header
    assert "casadi_real" not in header and "casadi_int" not in header and "#include" not in header


def test_refusals_are_error_codes_and_change_nothing(fish, api):
    before, state = fish.params_vector(), fish.state()
    value = ctypes.c_double()
    assert fish.set_param(b"c_dd0", 1.0) == ERR_NAME
    assert fish.get_param(b"no_such", ctypes.byref(value)) == ERR_NAME
    for name, bad in [(b"c_d0", -0.1), (b"c_d0", math.nan), (b"K_s", math.inf), (b"d", -1e-9), (b"nu1", -2.0)]:
        assert fish.set_param(name, bad) == ERR_RANGE, (name, bad)
    for gait in [(0.0, 0.085, 0.0), (2.0, -0.01, 0.0), (2.0, 0.085, math.nan), (math.inf, 0.085, 0.0)]:
        assert fish.set_gait(*gait) == ERR_RANGE
    for h in (0.0, -1 / 300, math.nan):
        assert fish.step(h) == ERR_RANGE
    assert fish.reset(math.nan, 0.0, 0.0) == ERR_RANGE
    np.testing.assert_array_equal(fish.params_vector(), before)
    np.testing.assert_array_equal(fish.state(), state)
    # The lower bound is the manifest's minimum: a current may flow either way, c_d0 = 0 is allowed.
    assert fish.set_param(b"u_cx", -0.2) == OK and fish.set_param(b"c_d0", 0.0) == OK
    assert fish.get_param(b"u_cx", ctypes.byref(value)) == OK and value.value == -0.2
    assert api.werofi_set_param(None, b"c_d0", 1.0) == ERR_NULL and api.werofi_step(None, 0.01) == ERR_NULL
    assert len({api.werofi_strerror(c) for c in range(-5, 1)}) == 6


def test_gait_reset_and_steps_are_the_runtimes_to_the_last_bit(fish, model):
    assert fish.set_gait(1.5, 0.07, 0.2) == OK and fish.set_param(b"c_s", 0.01) == OK
    assert fish.set_param(b"k2", 0.8) == OK  # k2 != k1: the bias bends arc 2 too
    p = experiment_params(model, 1.5, 0.07, 0.2, c_s=0.01, k2=0.8)
    np.testing.assert_array_equal(fish.params_vector(), p)
    assert fish.reset(0.7, 0.1, -0.2) == OK
    x0 = initial_state(model, p, heading=0.7, position=(0.1, -0.2))
    np.testing.assert_array_equal(fish.state(), x0)
    assert x0[model.state_index("Phi")] != 0.0  # the bias bends the tail at rest: Phi at beta_2(0)/2
    for _ in range(500):
        assert fish.step(1 / 300) == OK
    traj, failed = model.simulate_steps(x0, p, 1 / 300, 500)
    assert failed == 0
    np.testing.assert_array_equal(fish.state(), traj[-1])
    assert fish.time() == pytest.approx(500 / 300, rel=1e-12)
    pos, vel, tau, power, xdot = D2(), D2(), D2(), D2(), (ctypes.c_double * 14)()
    assert fish.marker(pos, vel) == OK and fish.servo(tau, power) == OK and fish.derivatives(xdot) == OK
    np.testing.assert_array_equal(np.array(pos), marker_track(model, traj[-1:], p)[0][0])
    servo = evaluate(model, traj[-1:], p)
    np.testing.assert_allclose(np.array(tau), servo["tau"][0], rtol=1e-13, atol=1e-15)
    np.testing.assert_allclose(np.array(power), servo["P"][0], rtol=1e-13, atol=1e-15)
    ode = np.asarray(model.function("ode")(traj[-1], p)).ravel()
    np.testing.assert_array_equal(np.array(xdot), ode)
    assert np.linalg.norm(np.array(vel)) > 0.01  # it swims


def test_a_diverging_step_is_refused_and_keeps_the_state(fish):
    for _ in range(300):
        assert fish.step(1 / 300) == OK
    state, t = fish.state(), fish.time()
    status = OK
    for _ in range(50):  # a step far beyond RK4's stability limit: the state runs away within a few
        status = fish.step(5.0)
        if status != OK:
            break
        state, t = fish.state(), fish.time()
    assert status == ERR_DIVERGED
    np.testing.assert_array_equal(fish.state(), state)
    assert fish.time() == t
    bad = (ctypes.c_double * 14)(*([math.nan] + [0.0] * 13))
    assert fish.set_state(bad) == ERR_RANGE


def test_handles_share_nothing_across_threads(api):
    """Four threads step four fish at once (ctypes releases the GIL); each ends where it does alone."""
    drags = (0.5, 1.0, 2.0, 4.0)

    def swim(c_d0: float, out: dict) -> None:
        f = Fish(api)
        assert f.set_param(b"c_d0", c_d0) == OK
        for _ in range(1500):
            assert f.step(1 / 300) == OK
        out[c_d0] = f.state()
        api.werofi_free(f.m)

    alone: dict[float, np.ndarray] = {}
    for c in drags:
        swim(c, alone)
    together: dict[float, np.ndarray] = {}
    threads = [threading.Thread(target=swim, args=(c, together)) for c in drags]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    for c in drags:
        np.testing.assert_array_equal(together[c], alone[c])
    assert len({float(s[0]) for s in alone.values()}) == len(drags)  # four different swims
