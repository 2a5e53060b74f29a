"""The package as a user installs it: a wheel, in a fresh venv, outside the checkout.

The wheel is built from this checkout and installed with pip into a new venv in a
temporary folder. The venv reuses the test environment's dependencies (casadi, numpy,
scipy, matplotlib, sympy) through a path file, so nothing is downloaded again, but not
its editable werofi_cg: the path file adds a folder to sys.path without running the path
files inside it. Every command then runs with the temporary folder as its working
directory and a fresh library cache, so the compiled model must come from the C the
wheel carries.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import sysconfig
from pathlib import Path

import pytest

pytestmark = pytest.mark.slow  # over 20 s each: `make test-all` runs them

ROOT = Path(__file__).resolve().parents[1]


def _run(cmd: list[str], cwd: Path, env: dict[str, str], ok: bool = True) -> subprocess.CompletedProcess:
    done = subprocess.run(cmd, cwd=cwd, env=env, capture_output=True, text=True, timeout=600)
    if ok:
        assert done.returncode == 0, f"{cmd}: exit {done.returncode}\n{done.stdout}\n{done.stderr}"
    return done


@pytest.fixture(scope="module")
def venv(tmp_path_factory) -> tuple[Path, Path, dict[str, str]]:
    tmp = tmp_path_factory.mktemp("wheel")
    env = {k: v for k, v in os.environ.items() if not k.startswith("WEROFI_") and k != "PYTHONPATH"}
    env["WEROFI_CACHE"] = str(tmp / "cache")
    _run([sys.executable, "-m", "pip", "wheel", "--no-deps", "-q", "-w", str(tmp / "dist"), str(ROOT)], tmp, env)
    (wheel,) = (tmp / "dist").glob("werofi_cg-*.whl")
    _run([sys.executable, "-m", "venv", str(tmp / "v")], tmp, env)
    python = tmp / "v" / "bin" / "python"
    site = Path(
        _run([str(python), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"], tmp, env).stdout.strip()
    )
    (site / "werofi_test_deps.pth").write_text(sysconfig.get_paths()["purelib"] + "\n")
    _run([str(python), "-m", "pip", "install", "--no-deps", "-q", str(wheel)], tmp, env)
    return tmp, python, env


def test_installed_package_simulates_from_its_own_c(venv):
    tmp, python, env = venv
    code = (
        "import sys, werofi_cg\n"
        "from werofi_cg.model.compiled import compiled\n"
        "assert 'site-packages' in werofi_cg.__file__, werofi_cg.__file__\n"
        "swim = werofi_cg.simulate(duration=2.0)\n"
        "m = compiled()\n"
        "assert m.generated.name == '_generated' and 'site-packages' in str(m.generated), m.generated\n"
        "assert str(m.library).startswith(sys.argv[1]), m.library\n"
        "assert 'sympy' not in sys.modules\n"
        "assert m.effects['servo_bandwidth'] == ('tau_s',) and m.index('tau_s') == 32, m.effects\n"
        "print(swim.U)\n"
    )
    done = _run([str(python), "-c", code, env["WEROFI_CACHE"]], tmp, env)
    assert float(done.stdout) > 0.01
    assert "compiling the model" in done.stderr  # built on first use, with one line saying so
    again = _run([str(python), "-c", code, env["WEROFI_CACHE"]], tmp, env)
    assert "compiling" not in again.stderr  # and reused from the cache


def test_installed_commands_synthesize_and_identify(venv):
    tmp, python, env = venv
    data, fit = tmp / "data", tmp / "fit"
    shutil.rmtree(data, ignore_errors=True)
    shutil.rmtree(fit, ignore_errors=True)
    synth = [str(python), "-m", "werofi_cg.synth", "--out", str(data), "--seed", "3", "--rate", "50"]
    synth += ["--experiment", "f=2,duration=8", "--experiment", "f=3,duration=8,heading=1"]
    _run(synth, tmp, env)
    _run([str(python), "-m", "werofi_cg.identify", str(data), "--out", str(fit), "--quiet"], tmp, env)
    assert (fit / "fit.json").is_file()
    sim = _run([str(python), "-m", "werofi_cg.simulate", "--duration", "3"], tmp, env)
    assert "steady speed U" in sim.stdout


def test_installed_package_adds_an_effect_with_one_flag(venv):
    tmp, python, env = venv
    effects = tmp / "my_effects"
    shutil.rmtree(effects, ignore_errors=True)
    _run([str(python), "-m", "werofi_cg.effect", "new", "cable_drag", "--out", str(effects)], tmp, env)
    base = _run([str(python), "-m", "werofi_cg.simulate", "--duration", "4"], tmp, env)
    done = _run(
        [str(python), "-m", "werofi_cg.simulate", "--duration", "4", "--effects", str(effects), "--set", "c_cd=1.0"],
        tmp,
        env,
    )
    assert "deriving the model with cable_drag" in done.stderr  # derived from the installed codegen
    u_base = float(base.stdout.split("U = ")[1].split()[0])
    u_drag = float(done.stdout.split("U = ")[1].split()[0])
    assert u_drag < u_base  # the template's linear drag slows the fish
