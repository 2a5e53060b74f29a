"""A broken effect file is refused up front: one line naming the file, exit code 2, nothing written."""

import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

HEADER = """\
from dataclasses import dataclass

import sympy as sp

from codegen.effects.base import Effect, LinkForce, Terms, effect_param


@dataclass(frozen=True)
class Bad(Effect):
    name = "{name}"
    parameters = (effect_param("{param}", "-", 1.0, "a test parameter", 0.1),)

    def terms(self, ctx):
{body}


EFFECT = Bad()
"""


def effect_source(body: str, name: str = "bad_effect", param: str = "c_bad") -> str:
    """An effect file whose terms(ctx) is ``body`` (indented into the method)."""
    return HEADER.format(name=name, param=param, body=textwrap.indent(textwrap.dedent(body).strip(), " " * 8))


GOOD_TERMS = 'return Terms(loads=(LinkForce(0, (-ctx.p["c_bad"], 0), "head"),))'

CASES = {
    "syntax_error": ({"broken.py": "def terms(:\n"}, "syntax error"),
    "import_raises": ({"raises.py": "import no_such_module_anywhere\n"}, "ModuleNotFoundError"),
    "no_effect": ({"empty.py": "X = 1\n"}, "defines no EFFECT"),
    "effect_not_an_effect": ({"number.py": "EFFECT = 3\n"}, "not an instance of an Effect subclass"),
    "terms_wrong_type": ({"wrong.py": effect_source("return [1, 2]")}, "must return a Terms"),
    "terms_returns_none": ({"none.py": effect_source("pass")}, "must return a Terms, got NoneType"),
    "clash_hydro": ({"clash.py": effect_source(GOOD_TERMS.replace("c_bad", "c_m"), param="c_m")}, "'c_m'"),
    "clash_cpg": ({"clash2.py": effect_source(GOOD_TERMS.replace("c_bad", "nu1"), param="nu1")}, "'nu1'"),
    "clash_library_effect": ({"clash3.py": effect_source(GOOD_TERMS.replace("c_bad", "u_cx"), param="u_cx")}, "u_cx"),
    "clash_other_user_effect": (
        {"a_one.py": effect_source(GOOD_TERMS, name="one"), "b_two.py": effect_source(GOOD_TERMS, name="two")},
        "'c_bad'",
    ),
    "effect_name_taken": ({"dup.py": effect_source(GOOD_TERMS, name="water_current")}, "water_current"),
    "unknown_parameter": (
        {"keyerr.py": effect_source('return Terms(loads=(LinkForce(0, (ctx.p["nope"], 0)),))')},
        "nope",
    ),
    "unknown_attribute": ({"attr.py": effect_source("return Terms(loads=(LinkForce(0, (ctx.nope, 0)),))")}, "nope"),
    "unknown_symbol": ({"sym.py": effect_source('return Terms(loads=(LinkForce(0, (sp.Symbol("zz"), 0)),))')}, "zz"),
    "link_out_of_range": ({"link.py": effect_source('return Terms(loads=(LinkForce(9, (ctx.p["c_bad"], 0)),))')}, "9"),
    "current_one_component": ({"cur.py": effect_source('return Terms(current=(ctx.p["c_bad"],))')}, "current"),
}


def run_codegen(*args: str) -> subprocess.CompletedProcess:
    cmd = [sys.executable, "-m", "codegen", *args]
    env = {k: v for k, v in os.environ.items() if k != "WEROFI_EXTRA_EFFECTS"}  # only --effects counts here
    return subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, env=env)


def assert_refused(done: subprocess.CompletedProcess, file_name: str, fragment: str) -> None:
    assert done.returncode == 2, done.stderr
    assert "Traceback" not in done.stderr
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1, done.stderr
    assert file_name in lines[0] and fragment in lines[0], lines[0]
    assert done.stdout == ""


@pytest.mark.parametrize("case", sorted(CASES))
def test_broken_effect_file_is_refused(tmp_path, case):
    files, fragment = CASES[case]
    folder = tmp_path / "fx"
    folder.mkdir()
    for name, text in files.items():
        (folder / name).write_text(text)
    out = tmp_path / "out"
    done = run_codegen("--out", str(out), "--effects", str(folder))
    assert_refused(done, sorted(files)[-1], fragment)
    assert not out.exists()


def test_refusal_leaves_an_existing_output_folder_alone(tmp_path):
    folder = tmp_path / "fx"
    folder.mkdir()
    (folder / "keyerr.py").write_text(effect_source('return Terms(loads=(LinkForce(0, (ctx.p["nope"], 0)),))'))
    out = tmp_path / "out"
    out.mkdir()
    (out / "manifest.json").write_text("old\n")
    done = run_codegen("--out", str(out), "--effects", str(folder))
    assert_refused(done, "keyerr.py", "nope")
    assert [p.name for p in out.iterdir()] == ["manifest.json"]
    assert (out / "manifest.json").read_text() == "old\n"


def test_missing_effect_folder_is_refused(tmp_path):
    done = run_codegen("--out", str(tmp_path / "out"), "--effects", str(tmp_path / "nowhere"))
    assert_refused(done, "nowhere", "no such effect folder")
    assert not (tmp_path / "out").exists()


def test_a_good_user_effect_passes_the_checks(tmp_path):
    # The template with correct terms loads and gathers: what fails above is each case, not the template.
    import sympy as sp

    from codegen.context import build_context
    from codegen.effects import library, parameter_layout
    from codegen.fish import WEROFI
    from codegen.kinematics import chain_kinematics
    from codegen.loads import gather
    from codegen.vectors import state_names

    folder = tmp_path / "fx"
    folder.mkdir()
    (folder / "good.py").write_text(effect_source(GOOD_TERMS, name="good_for_test"))
    effects = library([folder])
    p = {q.name: sp.Symbol(q.name) for q in parameter_layout(effects)}
    kin = chain_kinematics(WEROFI)
    ctx = build_context(WEROFI, kin, p, {n: sp.Symbol(n) for n in state_names(WEROFI)})
    gathered = gather(effects, ctx, tuple(kin.coordinate_index))
    assert effects[-1].name == "good_for_test"
    assert gathered.loads[-1].force[0] == -p["c_bad"]


def test_the_legacy_environment_variable_is_checked_too(tmp_path):
    folder = tmp_path / "fx"
    folder.mkdir()
    (folder / "empty.py").write_text("X = 1\n")
    env = os.environ | {"WEROFI_EXTRA_EFFECTS": str(folder)}
    cmd = [sys.executable, "-m", "codegen", "--out", str(tmp_path / "out")]
    done = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, env=env)
    assert_refused(done, "empty.py", "defines no EFFECT")
    assert not (tmp_path / "out").exists()
