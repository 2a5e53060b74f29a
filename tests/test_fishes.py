"""Fish description files: WE-Rofi's reproduces generated/, the serial fish's says what the paper says,
and a malformed file is refused with one line naming the file and the key, before anything is written.
"""

from __future__ import annotations

import filecmp
import math
import os
import subprocess
import sys
import tomllib
from pathlib import Path

import numpy as np
import pytest

from codegen.fish import FishError, load_fish
from codegen.units import QuantityError, quantity

ROOT = Path(__file__).resolve().parents[1]
FISHES = ROOT / "fishes"
WEROFI, SHARK = FISHES / "werofi.toml", FISHES / "robotshark.toml"


def test_the_werofi_file_writes_generated_byte_for_byte(tmp_path):
    env = os.environ | {"PYTHONHASHSEED": "random"}
    cmd = [sys.executable, "-m", "codegen", "--fish", str(WEROFI), "--out", str(tmp_path)]
    subprocess.run(cmd, cwd=ROOT, env=env, check=True, capture_output=True)
    committed = sorted(p.name for p in (ROOT / "generated").iterdir())
    assert committed == sorted(p.name for p in tmp_path.iterdir())
    for name in committed:
        assert filecmp.cmp(ROOT / "generated" / name, tmp_path / name, shallow=False), name


def test_the_werofi_file_is_table_ii():
    chain = load_fish(WEROFI)
    masses = [lk.mass for lk in chain.links]
    assert masses == [2.2842, 0.0750, 0.0393, 0.0615]
    assert sum(masses) == pytest.approx(2.460)  # docs/model.md: Table II's masses, not the text's 2.025 kg
    assert [lk.area_y for lk in chain.links] == [v * 1e-4 for v in (342.00, 67.20, 43.20, 53.40)]
    assert chain.body_length == pytest.approx(0.5585)
    assert [lk.yaw_inertia for lk in chain.links][0] == pytest.approx(2.2842 * (0.263**2 + 0.09**2) / 12)
    assert chain.coordinates == ("X", "Y", "Theta", "Phi") and chain.prescribed_inputs == ("beta1", "beta2")
    assert [(w.gain, w.spans) for w in chain.wires] == [("k1", ("beta1",)), ("k2", ("beta1", "beta2"))]


def test_the_serial_fish_is_the_papers_size_and_mass():
    chain = load_fish(SHARK)
    assert chain.body_length == pytest.approx(0.650, abs=1e-12)
    assert sum(lk.mass for lk in chain.links) == pytest.approx(2.498, abs=1e-12)
    widths = [lk.width for lk in chain.links]
    assert max(widths) == pytest.approx(0.120)
    # Four servo joints: the first and last follow the CPG, the middle two hold still.
    drives = [type(s.drive).__name__ for s in chain.servos]
    assert drives == ["CpgDrive", "HoldDrive", "HoldDrive", "CpgDrive"]
    assert [s.drive.oscillator for s in (chain.servos[0], chain.servos[3])] == [1, 2]
    # Box areas where none are given: S_x = w h, S_y = l h.
    l1 = chain.links[1]
    assert l1.area_x == pytest.approx(0.100 * 0.120) and l1.area_y == pytest.approx(0.075 * 0.120)
    # The fin is WE-Rofi's, and every hydrodynamic coefficient is WE-Rofi's Table III value.
    fin, we = chain.links[-1], load_fish(WEROFI).links[-1]
    assert (fin.mass, fin.length, fin.area_x, fin.area_y) == (we.mass, we.length, we.area_x, we.area_y)
    table3 = {q.name: q.default for q in load_fish(WEROFI).hydro}
    assert all(table3[q.name] == q.default for q in chain.hydro)


def test_every_assumption_of_the_serial_fish_is_written_in_its_file():
    text = SHARK.read_text()
    for reason in ("WE-Rofi's Table III", "per unit area", "standard servo", "150 g", "WE-Rofi's (Table II L3"):
        assert reason in text, reason


def test_quantities_convert_and_refuse_units_of_another_kind():
    assert quantity("117.00 cm^2", "area") == 117.00 * 1e-4  # the same bits as the paper's cm^2 times 1e-4
    assert quantity("263 mm", "length") == pytest.approx(0.263)
    assert quantity("90 deg", "angle") == pytest.approx(math.pi / 2)
    for value, kind, message in [
        ("2.28 m", "mass", "'m' is a unit of length, in the place of a mass"),
        (0.263, "length", "with its unit"),
        ("kg 2.2", "mass", "the number comes first"),
        ("3 furlongs", "length", "unknown unit 'furlongs'"),
        ("nan kg", "mass", "finite"),
    ]:
        with pytest.raises(QuantityError, match=message):
            quantity(value, kind)


def _mutate(text: str, old: str, new: str, count: int = 1) -> str:
    assert old in text, old
    return text.replace(old, new, count)


WE_TEXT, SHARK_TEXT = WEROFI.read_text(), SHARK.read_text()
#: (a malformed file, what the one line must say): the key's place and what is wrong.
CORPUS = {
    "missing_field": (_mutate(SHARK_TEXT, 'mass = "0.150 kg"\n', ""), "link 'L1': mass: missing"),
    "negative_mass": (_mutate(SHARK_TEXT, 'mass = "0.150 kg"', 'mass = "-0.150 kg"'), "mass: must be positive"),
    "unknown_joint_type": (_mutate(SHARK_TEXT, 'type = "servo"', 'type = "hinge"'), "'hinge' is not a joint type"),
    "name_used_twice": (_mutate(SHARK_TEXT, 'name = "L2"', 'name = "L1"'), "the name 'L1' is used twice"),
    "unit_in_the_wrong_place": (_mutate(SHARK_TEXT, '"1.9865 kg"', '"1.9865 m"'), "'m' is a unit of length"),
    "bare_number_for_a_length": (_mutate(SHARK_TEXT, 'length = "0.2895 m"', "length = 0.2895"), "with its unit"),
    "unknown_key": (
        _mutate(SHARK_TEXT, 'width = "0.120 m"', 'widht = "0.120 m"'),
        "width: missing; is 'widht' it, misspelt?",
    ),
    "not_toml": (_mutate(SHARK_TEXT, "[[joint]]", "[[joint]"), "not TOML"),
    "not_serial": (_mutate(SHARK_TEXT, 'parent = "L1"', 'parent = "L0"'), "the chain is serial"),
    "servo_twice": (_mutate(SHARK_TEXT, 'servo = "servo2"', 'servo = "servo1"'), "servo 'servo1': drives 2"),
    "unused_coefficient": (
        SHARK_TEXT + '\n[[coefficient]]\nname = "c_x"\nkind = "drag"\nvalue = 1.0\ndescription = "spare"\n',
        "coefficient 'c_x': declared but acts on nothing",
    ),
    "wire_off_its_arc": (_mutate(WE_TEXT, 'spans = ["J1", "J2"]', 'spans = ["J2", "J1"]'), "consecutive arcs"),
    "a_generators_own_name": (_mutate(WE_TEXT, 'input = "beta2"', 'input = "l1"'), "'l1' is one the derivation uses"),
    "wrong_format": (_mutate(SHARK_TEXT, "format = 1", "format = 2"), "format: this reader knows format 1"),
    "empty": ("", "format: missing"),
    "oscillator_not_an_integer": (_mutate(SHARK_TEXT, "oscillator = 1", "oscillator = 1.0"), "expected 1 or 2"),
    "unknown_drive": (_mutate(SHARK_TEXT, 'drive = "hold"', 'drive = "brake"'), "'brake' is not a servo drive"),
}


@pytest.mark.parametrize("case", sorted(CORPUS))
def test_a_malformed_fish_is_one_line_naming_the_file_and_key_and_writes_nothing(case, tmp_path):
    text, message = CORPUS[case]
    path = tmp_path / f"{case}.toml"
    path.write_text(text)
    out = tmp_path / "out"
    done = subprocess.run(
        [sys.executable, "-m", "codegen", "--fish", str(path), "--out", str(out)],
        cwd=ROOT,
        capture_output=True,
        text=True,
    )
    assert done.returncode == 2, done.stderr
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in done.stderr, done.stderr
    assert lines[0].startswith(f"codegen: error: {path}: ") and message in lines[0], lines[0]
    assert not out.exists()


def test_the_manifest_names_the_fish_for_the_runtime():
    import json

    man = json.loads((ROOT / "generated" / "manifest.json").read_text())
    fish = man["fish"]
    assert fish["name"] == "WE-Rofi" and fish["coordinates"] == ["X", "Y", "Theta", "Phi"]
    assert fish["passive"] == [{"coordinate": "Phi", "rest": "beta2"}]
    assert [s["torque_limit"] for s in fish["servos"]] == [1.0, 1.0] and fish["servos"][1]["power_limit"] == 12.0


def test_the_fish_files_document_themselves():
    # Every entry is a table of its own with a name, and the files read as TOML by any reader.
    for path in (WEROFI, SHARK):
        doc = tomllib.loads(path.read_text())
        assert {"link", "joint", "servo", "coefficient"} <= set(doc)
        assert all("name" in entry for key in ("link", "joint", "servo") for entry in doc[key])


def test_the_serial_fish_derives_and_its_c_api_compiles(tmp_path):
    subprocess.run(
        [sys.executable, "-m", "codegen", "--fish", str(SHARK), "--out", str(tmp_path)], cwd=ROOT, check=True
    )
    names = sorted(p.name for p in tmp_path.iterdir())
    assert names == ["manifest.json"] + [f"robotshark{s}" for s in (".c", ".h", "_api.c", "_api.h", "_sim.c", "_sim.h")]
    done = subprocess.run(
        ["gcc", "-Wall", "-Werror", "-c", str(tmp_path / "robotshark_api.c"), "-o", str(tmp_path / "api.o")],
        capture_output=True,
        text=True,
    )
    assert done.returncode == 0, done.stderr
    header = (tmp_path / "robotshark_api.h").read_text()
    assert "int robotshark_servo(robotshark_model *m, double tau[4], double power[4]);" in header
    assert "Phi" not in header and "werofi_model" not in header and "WEROFI_" not in header


def test_fish_load_refuses_in_process_too():
    with pytest.raises(FishError, match="no such fish description file"):
        load_fish(ROOT / "fishes" / "nowhere.toml")
    assert np.isfinite(load_fish(SHARK).links[0].yaw_inertia)


LINK_MAIN = r"""
#include <stdio.h>
#include "werofi_api.h"
#include "robotshark_api.h"
int main(void) {
    werofi_model *a = werofi_model_new();
    robotshark_model *b = robotshark_model_new();
    if (!a || !b || robotshark_set_gait(b, 1.5, 0.085, 0.0) != ROBOTSHARK_OK) return 1;
    if (werofi_set_gait(a, 1.5, 0.085, 0.0) != WEROFI_OK) return 1;
    for (int k = 0; k < 900; ++k) if (werofi_step(a, 1.0 / 300) || robotshark_step(b, 1.0 / 300)) return 1;
    double pa[2], pb[2], tau[4], power[4];
    werofi_marker(a, pa, NULL);
    robotshark_marker(b, pb, NULL);
    if (robotshark_servo(b, tau, power) != ROBOTSHARK_OK) return 1;
    printf("%.17g %.17g %.17g %.17g %.17g %.17g\n", pa[0], pa[1], pb[0], pb[1], tau[0], power[1]);
    werofi_free(a);
    robotshark_free(b);
    return 0;
}
"""


@pytest.mark.slow  # two CasADi C files compiled: over 20 s
def test_werofi_and_the_serial_fish_link_into_one_program_and_step_as_the_runtime(tmp_path):
    from cbuild import HAVE_CC, STRICT, gcc, run

    from werofi_cg.model.chunks import over_states
    from werofi_cg.model.compiled import compiled
    from werofi_cg.model.fishes import fish_model
    from werofi_cg.model.simulation import experiment_params, initial_state, marker_track

    if not HAVE_CC:
        pytest.skip("needs gcc")
    folders = {"werofi": ROOT / "generated", "robotshark": fish_model("robotshark", quiet=True)}
    objects = []
    for stem, folder in folders.items():
        for src, flags in ((f"{stem}.c", ["-O1"]), (f"{stem}_api.c", STRICT)):
            objects.append(tmp_path / f"{src}.o")
            gcc(*flags, f"-I{folder}", "-c", folder / src, "-o", objects[-1])
    (tmp_path / "main.c").write_text(LINK_MAIN)
    exe = tmp_path / "both"
    gcc(*STRICT, *(f"-I{f}" for f in folders.values()), tmp_path / "main.c", *objects, "-lm", "-o", exe)
    values = [float(v) for v in run(exe).split()]
    for k, (stem, folder) in enumerate(folders.items()):
        model = compiled(folder)
        p = experiment_params(model, 1.5, 0.085, 0.0)
        traj, failed = model.simulate_steps(initial_state(model, p), p, 1 / 300, 900)
        assert failed == 0
        np.testing.assert_allclose(values[2 * k : 2 * k + 2], marker_track(model, traj[-1:], p)[0][0], atol=1e-12)
        if stem == "robotshark":
            servo = over_states(model, "servo", traj[-1:], p)
            assert values[4] == pytest.approx(servo["tau"][0, 0], rel=1e-12)
            assert values[5] == 0.0  # a held servo does no work
    assert abs(values[0] - values[2]) > 1e-3  # two fish, two swims
