"""The FMI 2.0 FMU of python -m werofi_cg.fmu, with FMPy as the real client.

FMPy validates the modelDescription.xml (schema, names, ModelStructure, units) and runs the
binary: its swims must be the runtime's (co-simulation at the same step to 1e-8 m, model
exchange under FMPy's CVode at a tight tolerance to 1e-5 m), its directional derivatives
those of finite differences, and a value out of range an fmi2Error with a logged sentence.
"""

from __future__ import annotations

import contextlib
import ctypes
import io
import json
import subprocess
import sys
import zipfile

import numpy as np
import pytest
from cbuild import HAVE_CC, ROOT, doc_blocks

fmpy = pytest.importorskip("fmpy")
from fmpy import extract, read_model_description, simulate_fmu  # noqa: E402
from fmpy.fmi2 import FMU2Model, FMU2Slave  # noqa: E402
from fmpy.validation import validate_fmu  # noqa: E402

import werofi_cg  # noqa: E402
from werofi_cg.cli.common import run  # noqa: E402
from werofi_cg.cli.fmu import main  # noqa: E402

pytestmark = pytest.mark.skipif(not HAVE_CC, reason="needs gcc")
OUTPUT = 0.02


@pytest.fixture(scope="module")
def fmus(tmp_path_factory) -> dict[str, str]:
    """One FMU of each kind (the CasADi object compiles once, into the cache)."""
    out = tmp_path_factory.mktemp("fmu")
    paths = {}
    for kind in ("both", "me", "cs"):
        paths[kind] = str(out / f"werofi_{kind}.fmu")
        assert run(main, ["--out", paths[kind], "--kind", kind]) == 0
    return paths


def _variables(path: str) -> dict[str, object]:
    return {v.name: v for v in read_model_description(path).modelVariables}


def test_fmpy_validates_both_kinds_and_the_description_is_complete(fmus, model):
    for kind, path in fmus.items():
        assert validate_fmu(path) == [], kind
        md = read_model_description(path)
        assert (md.modelExchange is not None) == (kind in ("both", "me"))
        assert (md.coSimulation is not None) == (kind in ("both", "cs"))
    md = read_model_description(fmus["both"])
    assert len({v.valueReference for v in md.modelVariables}) == len(md.modelVariables)  # all Reals, all unique
    assert md.modelExchange.providesDirectionalDerivative and md.coSimulation.providesDirectionalDerivative
    guids = {read_model_description(p).guid for p in fmus.values()}
    assert len(guids) == 3  # a hash of each description, never one constant
    v = _variables(fmus["both"])
    for name, info in model.param_info.items():
        if name in ("nu1", "nu2", "gamma1", "gamma2", "b1", "b2"):
            assert v[name].causality == "calculatedParameter"  # the gait sets them
            continue
        assert v[name].causality == "parameter" and v[name].variability == "tunable"
        assert float(v[name].start) == info.default and (v[name].unit or "-") == info.unit
    assert float(v["c_d0"].min) == 0.0 and float(v["frequency_hz"].max) == 15.0
    for name in ("x", "y", "speed", "heading", "fin_angle", "tau1", "tau2", "P1", "P2"):
        assert v[name].causality == "output"
    derivs = {d.variable.name: d.variable.derivative.name for d in md.derivatives}
    assert derivs == {f"der({s})": s for s in model.state_names}
    deps = {u.variable.name: {d.name for d in u.dependencies} for u in md.outputs}
    assert deps["heading"] == {"Theta"} and deps["x"] == {"X", "Theta"} and len(deps["tau1"]) > 8
    with zipfile.ZipFile(fmus["both"]) as zf:
        names = set(zf.namelist())
    assert {"sources/werofi.c", "sources/werofi_api.c", "sources/werofi_fmu.c", "binaries/linux64/werofi.so"} <= names
    assert not any(n.startswith("sources/fmi2") for n in names)  # the standard headers are the importer's


def _track(result) -> np.ndarray:
    return np.column_stack([result["x"], result["y"]])


def test_cosimulation_is_the_runtimes_swim_at_the_same_step(fmus):
    step = float(_variables(fmus["cs"])["step_s"].start)
    swim = werofi_cg.simulate(duration=10.0, rate=1 / OUTPUT, step=1 / 300)
    r = simulate_fmu(fmus["cs"], stop_time=10.0, output_interval=OUTPUT, start_values={"step_s": 1 / 300})
    assert np.max(np.abs(_track(r) - np.column_stack([swim.x, swim.y]))) < 1e-8
    assert swim.x[-1] < -0.5  # it swam
    # At its own start step (the runtime's choice for this gait), each 0.02 s interval in equal steps of at most it.
    n = int(np.ceil(OUTPUT / step - 1e-9))
    own = werofi_cg.simulate(duration=10.0, rate=1 / OUTPUT, step=OUTPUT / n)
    r = simulate_fmu(fmus["cs"], stop_time=10.0, output_interval=OUTPUT)
    assert np.max(np.abs(_track(r) - np.column_stack([own.x, own.y]))) < 1e-8
    assert werofi_cg.simulate(duration=10.0).step == step  # the start is the runtime's step for this swim


def test_model_exchange_under_cvode_is_the_runtimes_swim(fmus):
    fine = werofi_cg.simulate(duration=10.0, rate=1 / OUTPUT, tol=1e-7)
    r = simulate_fmu(fmus["me"], stop_time=10.0, output_interval=OUTPUT, relative_tolerance=1e-10)
    assert np.max(np.abs(_track(r) - np.column_stack([fine.x, fine.y]))) < 1e-5
    assert np.max(np.abs(r["speed"] - fine.speed)) < 1e-4


def test_start_values_change_the_swim_as_the_runtime_predicts(fmus):
    start = {"c_d0": 4.0, "bias_rad": 0.3, "frequency_hz": 2.5, "step_s": 1 / 300}
    r = simulate_fmu(fmus["both"], fmi_type="CoSimulation", stop_time=10.0, output_interval=OUTPUT, start_values=start)
    swim = werofi_cg.simulate(frequency=2.5, bias=0.3, duration=10.0, rate=1 / OUTPUT, step=1 / 300, c_d0=4.0)
    assert np.max(np.abs(_track(r) - np.column_stack([swim.x, swim.y]))) < 1e-8
    straight = werofi_cg.simulate(duration=10.0, rate=1 / OUTPUT, step=1 / 300)
    assert abs(r["y"][-1] - straight.y[-1]) > 0.05  # the bias turned it
    np.testing.assert_allclose(r["heading"], swim.q[:, 2], atol=1e-8)
    servo = swim.servo_track()
    np.testing.assert_allclose(np.column_stack([r["tau1"], r["tau2"]]), servo["tau"], atol=1e-8)


#: FMPy's logger proxy keeps the last logger given in a global of its own: one run per process.
REFUSAL = """
import json, sys
from fmpy import simulate_fmu
said = []
def logger(env, name, status, category, message):
    said.append([status, message.decode()])
try:
    simulate_fmu(sys.argv[1], stop_time=1.0, start_values=json.loads(sys.argv[2]), logger=logger, validate=False)
    print(json.dumps({"raised": None, "said": said}))
except Exception as exc:
    print(json.dumps({"raised": str(exc), "said": said}))
"""


def test_an_out_of_range_value_is_fmi2error_with_a_logged_sentence(fmus):
    for bad, words in (({"c_d0": -1.0}, "c_d0 = -1"), ({"frequency_hz": 50.0}, "frequency_hz = 50")):
        done = subprocess.run(
            [sys.executable, "-c", REFUSAL, fmus["cs"], json.dumps(bad)], capture_output=True, text=True, check=True
        )
        out = json.loads(done.stdout)  # the process survived the refusal and reports it
        assert "fmi2SetReal" in out["raised"] and "error" in out["raised"]
        assert any(status == 3 and words in text and "outside its range" in text for status, text in out["said"]), out
    # A calculated variable is not set either, and the instance goes on afterwards.
    md = read_model_description(fmus["cs"])
    vr = {v.name: v.valueReference for v in md.modelVariables}
    slave = FMU2Slave(guid=md.guid, unzipDirectory=extract(fmus["cs"]), modelIdentifier=md.coSimulation.modelIdentifier)
    slave.instantiate()
    for name in ("nu1", "x", "X"):
        with pytest.raises(Exception, match="fmi2Error|error"):
            slave.setReal([vr[name]], [1.0])
    slave.setReal([vr["c_d0"]], [3.0])
    assert slave.getReal([vr["c_d0"]]) == [3.0]
    slave.freeInstance()


def test_a_guid_of_another_build_is_refused(fmus):
    md = read_model_description(fmus["me"])
    other = read_model_description(fmus["both"]).guid
    fmu = FMU2Model(guid=other, unzipDirectory=extract(fmus["me"]), modelIdentifier=md.modelExchange.modelIdentifier)
    with pytest.raises(Exception, match="instantiate"):
        fmu.instantiate()


def test_directional_derivatives_are_those_of_finite_differences(fmus):
    md = read_model_description(fmus["me"])
    vr = {v.name: v.valueReference for v in md.modelVariables}
    fmu = FMU2Model(guid=md.guid, unzipDirectory=extract(fmus["me"]), modelIdentifier=md.modelExchange.modelIdentifier)
    fmu.instantiate()
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    states = list(werofi_cg.simulate(duration=3.0, bias=0.2).states[-1])  # a fish swimming and turning
    nx = len(states)
    xs = (ctypes.c_double * nx)(*states)
    fmu.setContinuousStates(xs, nx)
    unknowns = [f"der({s})" for s in werofi_cg.compiled().state_names] + ["x", "y", "speed", "heading", "tau1", "P2"]
    u_refs = [vr[u] for u in unknowns]

    def values(x: list[float]) -> np.ndarray:
        fmu.setContinuousStates((ctypes.c_double * nx)(*x), nx)
        return np.array(fmu.getReal(u_refs))

    knowns = ["X", "Theta", "Phi", "dX", "dTheta", "dPhi", "xi1", "chi2", "c_d0", "K_s", "frequency_hz", "bias_rad"]
    for known in knowns:
        fmu.setContinuousStates(xs, nx)
        exact = np.array(fmu.getDirectionalDerivative(u_refs, [vr[known]], [1.0]))
        if known in werofi_cg.compiled().state_names:
            i = werofi_cg.compiled().state_index(known)
            h = 1e-6 * max(1.0, abs(states[i]))
            up, down = list(states), list(states)
            up[i] += h
            down[i] -= h
            fd = (values(up) - values(down)) / (2 * h)
        else:
            v0 = fmu.getReal([vr[known]])[0]
            h = 1e-6 * max(1.0, abs(v0))
            fmu.setReal([vr[known]], [v0 + h])
            hi = values(states)
            fmu.setReal([vr[known]], [v0 - h])
            lo = values(states)
            fmu.setReal([vr[known]], [v0])
            fd = (hi - lo) / (2 * h)
        np.testing.assert_allclose(exact, fd, rtol=1e-6, atol=1e-6 * (1 + np.abs(fd).max()), err_msg=known)
    # Several knowns at once: FMI's dv_unknown = J dv_known, the sum of the columns.
    fmu.setContinuousStates(xs, nx)
    both = fmu.getDirectionalDerivative(u_refs, [vr["dX"], vr["c_d0"]], [2.0, -1.0])
    cols = [np.array(fmu.getDirectionalDerivative(u_refs, [vr[k]], [1.0])) for k in ("dX", "c_d0")]
    np.testing.assert_allclose(both, 2 * cols[0] - cols[1], rtol=1e-12, atol=1e-14)
    fmu.terminate()
    fmu.freeInstance()


def _cli(*argv: str) -> tuple[int, str]:
    err = io.StringIO()
    with contextlib.redirect_stderr(err):
        code = run(main, list(argv))
    return code, err.getvalue()


def test_bad_options_are_one_line_and_exit_2(tmp_path, fmus):
    fit = tmp_path / "fit.json"
    cases = [
        ("--out", str(tmp_path / "a.fmu"), "--kind", "fmi3"),
        ("--out", str(tmp_path / "no" / "such" / "a.fmu")),
        ("--out", str(tmp_path / "a.zip")),
        ("--out", fmus["me"]),  # exists: --force to replace it
        ("--out", str(tmp_path / "a.fmu"), "--fit", str(fit)),
        ("--out", str(tmp_path / "a.fmu"), "--fit", str(tmp_path / "missing.json")),
    ]
    fit.write_text(json.dumps({"parameters": {"c_d0": 2.0, "c_t": 0.5}}))  # c_t: a fish with the tether effect
    for argv in cases:
        code, err = _cli(*argv)
        assert code == 2 and err.count("\n") == 1 and "error" in err, (argv, err)
    other = {"parameters": {"c_d0": 2.0}, "model": {"effects_in_model": ["tether_drag"]}}
    fit.write_text(json.dumps(other))
    code, err = _cli("--out", str(tmp_path / "a.fmu"), "--fit", str(fit))
    assert code == 2 and "another model" in err
    assert not (tmp_path / "a.fmu").exists() and not list(tmp_path.glob(".a.fmu*"))  # nothing written


def test_a_fit_gives_the_start_values(tmp_path):
    fit = tmp_path / "fit.json"
    fit.write_text(json.dumps({"parameters": {"c_d0": 3.25, "K_s": 1.2}, "fixed": {"nu1": 9.0}}))
    out = tmp_path / "fitted.fmu"
    assert _cli("--out", str(out), "--fit", str(fit), "--kind", "cs")[0] == 0
    v = _variables(str(out))
    assert float(v["c_d0"].start) == 3.25 and float(v["K_s"].start) == 1.2
    r = simulate_fmu(str(out), stop_time=4.0, output_interval=OUTPUT, start_values={"step_s": 1 / 300}, output=["x"])
    swim = werofi_cg.simulate(duration=4.0, rate=1 / OUTPUT, step=1 / 300, c_d0=3.25, K_s=1.2)
    assert np.max(np.abs(r["x"] - swim.x)) < 1e-8  # the gait, not the fit's nu1, sets the frequency
    assert _cli("--out", str(out), "--fit", str(fit), "--kind", "cs", "--force")[0] == 0


def test_the_docs_fmu_example_runs_as_written(tmp_path):
    doc = ROOT / "docs" / "embed.md"
    build = next(c for b in doc_blocks(doc, "sh") for c in b.splitlines() if "werofi_cg.fmu" in c)
    words = build.split("#")[0].split()
    assert words[:3] == ["python", "-m", "werofi_cg.fmu"]
    subprocess.run([sys.executable, *words[1:]], cwd=tmp_path, check=True, capture_output=True)
    example, measure = doc_blocks(doc, "python")[:2]
    out = subprocess.run([sys.executable, "-c", example], cwd=tmp_path, check=True, capture_output=True, text=True)
    x, y = float(out.stdout.split()[1]), float(out.stdout.split()[4])
    swim = werofi_cg.simulate(duration=10.0, bias=0.3, c_d0=2.0)
    assert (x, y) == pytest.approx((swim.x[-1], swim.y[-1]), abs=1e-4)  # at the FMU's own step_s: within the tol
    out = subprocess.run([sys.executable, "-c", measure], cwd=tmp_path, check=True, capture_output=True, text=True)
    assert float(out.stdout) < 1e-7  # the docs say 2.9e-8 m
