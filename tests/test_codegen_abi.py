"""The parameter vector is an ABI: a user's effect goes after every library parameter.

Adding examples/effects/tether_drag.py must not move ``u_cx`` or any other
library parameter; its own parameter comes after ``marker_x, marker_y``.
"""

import json
import os
from pathlib import Path

from codegen.chain import WEROFI
from codegen.derive import derive
from codegen.effects import in_layout_order, library, parameter_layout
from codegen.parameters import MARKER, SPINE

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = ROOT / "examples" / "effects"


def test_user_effect_moves_no_library_parameter():
    without = [q.name for q in parameter_layout(library())]
    with_user = [q.name for q in parameter_layout(library([EXAMPLES]))]
    assert with_user[: len(without)] == without  # every library index unchanged
    assert with_user[len(without) :] == ["c_t"]
    # The library's block ends with the marker, then the spine (appended later, after the marker).
    assert without[-len(MARKER) - len(SPINE) : -len(SPINE)] == [q.name for q in MARKER]
    assert without[-len(SPINE) :] == [q.name for q in SPINE]


def test_library_layout_is_the_committed_manifest():
    manifest = json.loads((ROOT / "generated" / "manifest.json").read_text())
    assert [q.name for q in parameter_layout(library())] == [r["name"] for r in manifest["parameters"]]


def test_user_effects_follow_the_library_in_the_order_given(tmp_path):
    # Two folders: their effects come in folder order (not alphabetical across folders), files by name within one.
    first, second = tmp_path / "z_first", tmp_path / "a_second"
    for folder in (first, second):
        folder.mkdir()
    source = (EXAMPLES / "tether_drag.py").read_text()
    for folder, stem, name, param in [
        (first, "b_file", "zeta", "c_z"),
        (first, "a_file", "omega", "c_o"),
        (second, "a_file", "alpha", "c_a"),
    ]:
        text = source.replace('"tether_drag"', f'"{name}"').replace('"c_t"', f'"{param}"')
        (folder / f"{stem}.py").write_text(text)
    effects = library([first, second])
    n_lib = len(library())
    assert [e.name for e in effects[n_lib:]] == ["omega", "zeta", "alpha"]
    names = [q.name for q in parameter_layout(effects)]
    assert names[-3:] == ["c_o", "c_z", "c_a"]
    # Passed in any order, derive puts the library's effects first, as in the layout.
    assert in_layout_order(effects[::-1])[:n_lib] == tuple(reversed(effects[:n_lib]))


def test_derived_model_with_a_user_effect_keeps_the_library_indices():
    manifest = json.loads((ROOT / "generated" / "manifest.json").read_text())
    model = derive(WEROFI, library([EXAMPLES]))
    names = [q.name for q in model.params]
    assert [s.name for s in model.p] == names
    for index, row in enumerate(manifest["parameters"]):
        assert names.index(row["name"]) == index, row["name"]
    assert names[-1] == "c_t" and names.index("c_t") == len(manifest["parameters"])
    assert [e.name for e in model.effects][-1] == "tether_drag"


def test_effect_folders_honour_the_legacy_environment_variable(tmp_path):
    from codegen.__main__ import effect_folders

    a, b = tmp_path / "a", tmp_path / "b"
    env = {"WEROFI_EXTRA_EFFECTS": f"{a}{os.pathsep}{b}"}
    assert effect_folders([b, tmp_path / "c"], env) == (a, b, tmp_path / "c")  # env first, each folder once
    assert effect_folders([], {}) == ()
