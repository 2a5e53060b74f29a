"""generated/ embeds with gcc and libm alone: prefixed symbols, two models in one program, the C API's examples.

The examples (examples/*.c) use only generated/werofi_api.h and are built as a user would,
with -std=c99 -Wall -Wextra -Werror, and once more with AddressSanitizer and UBSan; their
tracks are checked against the Python runtime.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from cbuild import (
    EXAMPLES,
    GENERATED,
    HAVE_CC,
    ROOT,
    SANITIZE,
    STRICT,
    casadi_object,
    doc_blocks,
    gcc,
    run,
    sanitizer_env,
)

from werofi_cg.model.simulation import experiment_params, initial_state, marker_track

pytestmark = pytest.mark.skipif(not HAVE_CC, reason="needs gcc")

MANIFEST = json.loads((GENERATED / "manifest.json").read_text())
H = 1 / 300
#: The C library's own symbols (libc, libm, the sanitizers' and the linker's) a generated object may use.
C_RUNTIME = {"cos", "sin", "sincos", "sqrt", "atan2", "fabs", "exp", "log", "pow", "tanh", "cosh", "sinh", "tan"}
C_RUNTIME |= {"calloc", "free", "memcpy", "memset", "strcmp", "getenv", "__cpu_model", "_GLOBAL_OFFSET_TABLE_"}


@pytest.fixture(scope="module")
def objects(tmp_path_factory) -> dict[str, Path]:
    """werofi.o (CasADi's C, the project's flags, cached across runs) and werofi_api.o (strict flags)."""
    out = tmp_path_factory.mktemp("embed")
    gcc(*STRICT, "-fPIC", f"-I{GENERATED}", "-c", GENERATED / "werofi_api.c", "-o", out / "werofi_api.o")
    return {"casadi": casadi_object(), "api": out / "werofi_api.o", "dir": out}


def _example(objects: dict[str, Path], name: str, flags: list[str], casadi: Path | None = None) -> Path:
    exe = objects["dir"] / f"{name}{'_san' if casadi else ''}"
    api = [GENERATED / "werofi_api.c"] if casadi else [objects["api"]]
    gcc(*flags, f"-I{GENERATED}", EXAMPLES / f"{name}.c", *api, casadi or objects["casadi"], "-lm", "-o", exe)
    return exe


def _symbols(obj: Path, defined: bool) -> list[str]:
    opt = "--defined-only" if defined else "--undefined-only"
    out = subprocess.run(["nm", "-g", opt, str(obj)], capture_output=True, text=True, check=True).stdout
    return [line.split()[-1] for line in out.splitlines() if line.strip() and not line.endswith(":")]


def test_every_global_symbol_of_the_generated_c_carries_the_prefix(objects, tmp_path):
    prefix = MANIFEST["prefix"]
    assert prefix == "werofi_"
    sim = tmp_path / "werofi_sim.o"
    gcc("-O0", f"-I{GENERATED}", "-c", GENERATED / "werofi_sim.c", "-o", sim)
    objs = [objects["casadi"], sim, objects["api"]]
    defined = [s for o in objs for s in _symbols(o, defined=True)]
    assert len(defined) > 250  # CasADi's functions, their meta functions, the loops, the API
    assert [s for s in defined if not s.startswith(prefix)] == []
    # Everything a generated object needs from elsewhere is another generated object's or the C library's.
    undefined = {s for o in objs for s in _symbols(o, defined=False)}
    assert {s for s in undefined if not s.startswith(prefix)} <= C_RUNTIME
    assert {s for s in undefined if s.startswith(prefix)} <= set(defined)
    # The manifest names what the C defines.
    rows = MANIFEST["functions"]
    assert {r["symbol"] for r in rows} <= set(defined)
    assert set(MANIFEST["loops"].values()) <= set(defined)
    assert all(
        r["casadi_name"] == f"{r['name'].split('_')[0]}_{prefix}casadi_{r['derivative_of']}"
        for r in rows
        if "derivative_of" in r
    )


def test_two_differently_prefixed_models_link_into_one_program(objects, tmp_path, model):
    other = tmp_path / "robo"
    gen = [sys.executable, "-m", "codegen", "--out", str(other), "--name", "robo", "--prefix", "robo_"]
    subprocess.run(gen, cwd=GENERATED.parent, check=True, capture_output=True)
    assert json.loads((other / "manifest.json").read_text())["sources"]["library"] == ["robo.c", "robo_sim.c"]
    main = tmp_path / "main.c"
    main.write_text(
        '#include <stdio.h>\n#include "werofi_api.h"\n#include "robo_api.h"\n#include "werofi_sim.h"\n'
        '#include "robo_sim.h"\n'
        "/* Names of the program's own that unprefixed generated code used to take. */\n"
        "int marker = 7;\ndouble ode(double t) { return 2 * t; }\n"
        "int main(void) {\n"
        "    werofi_model *a = werofi_model_new();\n    robo_model *b = robo_model_new();\n"
        '    if (!a || !b || robo_set_param(b, "c_d0", 4.0) != ROBO_OK) return 1;\n'
        "    for (int k = 0; k < 600; ++k) if (werofi_step(a, 1.0 / 300) || robo_step(b, 1.0 / 300)) return 1;\n"
        "    double pa[2], pb[2];\n    werofi_marker(a, pa, NULL);\n    robo_marker(b, pb, NULL);\n"
        '    printf("%.17g %.17g %.17g %.17g %d %g\\n", pa[0], pa[1], pb[0], pb[1], marker, ode(1.0));\n'
        "    werofi_free(a);\n    robo_free(b);\n    return WEROFI_NX == ROBO_NX ? 0 : 1;\n}\n"
    )
    objs = []
    for folder, stem in ((GENERATED, "werofi"), (other, "robo")):
        for src, flags in ((f"{stem}_sim.c", ["-O0"]), (f"{stem}_api.c", STRICT)):
            objs.append(tmp_path / f"{src}.o")
            gcc(*flags, f"-I{folder}", "-c", folder / src, "-o", objs[-1])
    gcc("-O0", "-c", other / "robo.c", "-o", tmp_path / "robo.o")
    exe = tmp_path / "both"
    gcc(*STRICT, f"-I{GENERATED}", f"-I{other}", main, *objs, objects["casadi"], tmp_path / "robo.o", "-lm", "-o", exe)
    values = [float(v) for v in run(exe).split()]
    assert values[4:] == [7.0, 2.0]  # the program's own marker and ode are its own
    for pos, params in ((values[0:2], {}), (values[2:4], {"c_d0": 4.0})):
        p = model.params(**params)
        traj, failed = model.simulate_steps(initial_state(model, p), p, H, 600)
        assert failed == 0
        np.testing.assert_allclose(pos, marker_track(model, traj[-1:], p)[0][0], rtol=0, atol=1e-12)
    assert abs(values[0] - values[2]) > 1e-4  # two models, two swims: a head that drags more is slower


def test_the_docs_c_example_builds_as_written_and_is_the_runtimes_swim(tmp_path, model):
    (tmp_path / "swim.c").write_text(doc_blocks(ROOT / "docs" / "embed.md", "c")[0])
    commands = [c for c in doc_blocks(ROOT / "docs" / "embed.md", "sh")[0].splitlines() if c.startswith("gcc")]
    assert len(commands) == 2 and "-Wall -Wextra" in commands[1]
    for command in commands:
        words = [
            w.replace("generated/", f"{GENERATED}/").replace("-Igenerated", f"-I{GENERATED}") for w in command.split()
        ]
        subprocess.run(words + ["-Werror"], cwd=tmp_path, check=True, capture_output=True)
    words = run(tmp_path / "swim").split()
    p = experiment_params(model, 2.0, 0.085, 0.3, c_d0=2.0)
    traj, _ = model.simulate_steps(initial_state(model, p), p, H, 3000)
    np.testing.assert_allclose([float(words[1]), float(words[4])], marker_track(model, traj[-1:], p)[0][0], atol=1e-4)
    assert abs(float(words[4])) > 0.05  # the bias turned it


def test_swim10_matches_python(objects, model):
    out = run(_example(objects, "swim10", STRICT))
    lines = dict(line.split(" ", 1) for line in out.splitlines())
    final = np.array(lines["final_state"].split(), dtype=float)
    p = model.params()
    traj, failed = model.simulate_steps(initial_state(model, p), p, H, 3000)
    assert failed == 0
    np.testing.assert_allclose(final, traj[-1], rtol=1e-12, atol=1e-12)
    _, speed = marker_track(model, traj[-300:], p)
    assert float(lines["mean_speed_last_second"]) == pytest.approx(speed.mean(), rel=1e-12)
    assert final[0] < -0.5  # it swam forward (-X) in 10 s


def _beats(out: str) -> tuple[list[tuple[int, float, np.ndarray]], int, np.ndarray]:
    beats, end = [], None
    for line in out.splitlines():
        words = line.split()
        if words[0] == "beat":
            beats.append((int(words[3]), float(words[5]), np.array([float(words[7]), float(words[9])])))
        elif words[0] == "reached":
            end = (int(words[2]), np.array([float(words[4]), float(words[6])]))
    assert end is not None, out[-500:]
    return beats, *end


def replay(model, beats, end_step: int) -> list[np.ndarray]:
    """The runtime's track for the same bias sequence: the marker at each beat's start, then at the end."""
    x = initial_state(model, experiment_params(model, 2.0, 0.085, 0.0))
    marks = []
    for k, (step, bias, _) in enumerate(beats):
        p = experiment_params(model, 2.0, 0.085, bias)
        marks.append(marker_track(model, x[None, :], p)[0][0])
        n = (beats[k + 1][0] if k + 1 < len(beats) else end_step) - step
        states, failed = model.simulate_steps(x, p, H, n)
        assert failed == 0
        x = states[-1]
    return [*marks, marker_track(model, x[None, :], p)[0][0]]


def test_heading_control_reaches_the_waypoint_on_the_runtimes_track(objects, model):
    exe = _example(objects, "heading_control", STRICT)
    for goal, turn in (((-3.0, -1.0), -1), ((-3.0, 1.0), 1)):
        beats, end_step, end = _beats(run(exe, *goal))
        assert np.hypot(*(end - goal)) < 0.1  # what "reached" means, checked here, not taken on trust
        # A waypoint below the start line needs a counter-clockwise turn: negative bias (b > 0 turns clockwise).
        assert turn * np.mean([b for _, b, _ in beats[4:]]) > 0.05
        marks = replay(model, beats, end_step)
        np.testing.assert_allclose([m for *_, m in beats] + [end], marks, rtol=0, atol=1e-12)
    # Without the controller the fish swims straight on and misses the waypoint by far.
    p = experiment_params(model, 2.0, 0.085, 0.0)
    traj, _ = model.simulate_steps(initial_state(model, p), p, H, end_step)
    straight = marker_track(model, traj, p)[0]
    assert np.min(np.hypot(straight[:, 0] + 3.0, straight[:, 1] - 1.0)) > 0.5


def test_a_waypoint_inside_the_turning_circle_is_circled_not_reached(objects):
    exe = _example(objects, "heading_control", STRICT)
    done = subprocess.run([str(exe), "-2", "2"], capture_output=True, text=True)
    assert done.returncode == 1 and done.stdout.splitlines()[-1].startswith("missed")
    bad = subprocess.run([str(exe), "-2", "north"], capture_output=True, text=True)
    assert bad.returncode == 2 and "usage" in bad.stderr and bad.stdout == ""


def test_examples_under_address_and_undefined_behaviour_sanitizers(objects, tmp_path):
    casadi = tmp_path / "werofi_san.o"
    gcc("-O0", "-fsanitize=address,undefined", "-c", GENERATED / "werofi.c", "-o", casadi)
    for name, args in (("heading_control", ()), ("swim10", ())):
        plain = run(_example(objects, name, STRICT), *args)
        checked = run(_example(objects, name, STRICT + SANITIZE, casadi), *args, env=sanitizer_env())
        assert_same_output(checked, plain)


def _number(word: str) -> float | None:
    try:
        return float(word)
    except ValueError:
        return None


def assert_same_output(got: str, want: str) -> None:
    """The same words, and the same numbers to 1e-12."""
    a, b = got.split(), want.split()
    assert len(a) == len(b) and [w for w in a if _number(w) is None] == [w for w in b if _number(w) is None]
    nums = [(_number(u), _number(v)) for u, v in zip(a, b) if _number(v) is not None]
    np.testing.assert_allclose([u for u, _ in nums], [v for _, v in nums], rtol=1e-12, atol=1e-12)


@pytest.mark.slow
def test_the_runtime_loads_a_model_of_another_prefix_from_its_manifest(tmp_path, model):
    """What another fish's folder needs (its own prefix and files): the runtime reads both from the manifest."""
    import casadi as ca

    from werofi_cg.model.compiled import CompiledModel

    other = tmp_path / "robo"
    gen = [sys.executable, "-m", "codegen", "--out", str(other), "--name", "robo", "--prefix", "robo_"]
    subprocess.run(gen, cwd=GENERATED.parent, check=True, capture_output=True)
    robo = CompiledModel(other)
    assert robo.library.name.startswith("librobo_") and robo.symbol("rk4") == "robo_casadi_rk4"
    p = model.params(c_d0=3.0)
    x0 = initial_state(robo, p, heading=0.4)
    np.testing.assert_array_equal(x0, initial_state(model, p, heading=0.4))
    mine, _ = robo.simulate_steps(x0, p, H, 600)
    ours, _ = model.simulate_steps(x0, p, H, 600)
    np.testing.assert_array_equal(mine, ours)
    np.testing.assert_array_equal(marker_track(robo, mine, p)[0], marker_track(model, ours, p)[0])
    # CasADi's AD through the library finds the derivatives under the names it looks for (build.py's -D).
    x, q = ca.MX.sym("x", 14), ca.MX.sym("p", len(p))
    jac = [ca.Function("j", [x, q], [ca.jacobian(m.function("rk4")(x, q, H), q)]) for m in (robo, model)]
    np.testing.assert_array_equal(np.asarray(jac[0](x0, p)), np.asarray(jac[1](x0, p)))


def test_codegen_refuses_a_prefix_that_is_no_c_identifier(tmp_path):
    for option in (["--prefix", "9fish_"], ["--prefix", "fish"], ["--name", "my-fish"]):
        done = subprocess.run(
            [sys.executable, "-m", "codegen", "--out", str(tmp_path / "x"), *option],
            cwd=GENERATED.parent,
            capture_output=True,
            text=True,
        )
        assert done.returncode == 2 and done.stderr.count("\n") == 1 and "C identifier" in done.stderr, option
        assert not (tmp_path / "x").exists()
