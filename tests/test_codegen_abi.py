"""The parameter vector is an ABI: nothing added later moves an index that existed before.

A user's effect goes after every library parameter (adding examples/effects/ must not
move ``u_cx`` or any other); a library effect added later (servo_bandwidth, the first)
goes at the end of the library block, after the spine, not by its module name among the
first effects.
"""

import json
import os
from dataclasses import dataclass
from pathlib import Path

import pytest

import codegen.effects as effects_pkg
from codegen.chain import WEROFI
from codegen.derive import derive
from codegen.effects import EffectError, in_layout_order, library, parameter_layout
from codegen.effects.base import Effect, Terms, effect_param
from codegen.parameters import MARKER, SPINE

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = ROOT / "examples" / "effects"
USER_EXAMPLES = ["t_60", "c_t"]  # servo_slew.py, tether_drag.py: by file name

#: The vector as first published (generated/manifest.json before servo_bandwidth): frozen.
PUBLISHED = (
    "c_m c_f0 c_f12 c_f3 c_d0 c_d12 c_d3 K_s c_n c_r c_my c_s d u_cx u_cy nu1 nu2 delta12 delta21 mu12 mu21 "
    "gamma1 gamma2 alpha b1 b2 k1 k2 marker_x marker_y EI_1 EI_2"
).split()


def test_published_indices_never_move_and_servo_bandwidth_is_appended():
    names = [q.name for q in parameter_layout(library())]
    assert names[: len(PUBLISHED)] == PUBLISHED
    assert names[len(PUBLISHED) :] == ["tau_s"] and names.index("tau_s") == 32


def test_user_effect_moves_no_library_parameter():
    without = [q.name for q in parameter_layout(library())]
    with_user = [q.name for q in parameter_layout(library([EXAMPLES]))]
    assert with_user[: len(without)] == without  # every library index unchanged
    assert with_user[len(without) :] == USER_EXAMPLES
    # The library's block: ... the marker, the spine (appended after the marker), then servo_bandwidth.
    assert without[-len(MARKER) - len(SPINE) - 1 : -len(SPINE) - 1] == [q.name for q in MARKER]
    assert without[-len(SPINE) - 1 : -1] == [q.name for q in SPINE]


@dataclass(frozen=True)
class _Future(Effect):
    """A library effect of the future (its module is made to look like one of the package's)."""

    name = "future_effect"
    parameters = (effect_param("c_future", "-", 1.0, "an effect the library gains later", 0.1),)

    def terms(self, ctx):
        return Terms()


def test_a_library_effect_added_later_is_appended_after_the_last_one(monkeypatch):
    # The mechanism, not only today's case: listed in APPENDED, it lands after tau_s and
    # before a user's parameters, whatever its module's name sorts as.
    effects = library([EXAMPLES])
    today = [q.name for q in parameter_layout(effects)]
    lib, user = today[: -len(USER_EXAMPLES)], today[-len(USER_EXAMPLES) :]
    _Future.__module__ = "codegen.effects.aaa_future"
    monkeypatch.setattr(effects_pkg, "APPENDED", (*effects_pkg.APPENDED, "aaa_future"))
    later = [q.name for q in parameter_layout((_Future(), *effects))]  # passed in any order
    assert later == lib + ["c_future"] + user


def test_a_library_module_listed_nowhere_is_refused(monkeypatch):
    # Its module name would otherwise decide its place and move every index after it.
    monkeypatch.setattr(effects_pkg, "APPENDED", ())
    with pytest.raises(EffectError, match=r"servo_bandwidth\.py: a library effect must be appended to APPENDED"):
        library()


def test_library_layout_is_the_committed_manifest():
    manifest = json.loads((ROOT / "generated" / "manifest.json").read_text())
    assert [q.name for q in parameter_layout(library())] == [r["name"] for r in manifest["parameters"]]
    (row,) = [r for r in manifest["parameters"] if r["name"] == "tau_s"]
    assert row["group"] == "effect" and row["unit"] == "s" and row["upper"] == 0.2 and row["typical"] == 0.03
    (eff,) = [e for e in manifest["effects"] if e["name"] == "servo_bandwidth"]
    assert eff["parameters"] == ["tau_s"] and "first-order lag" in eff["doc"]
    header = (ROOT / "generated" / "werofi_sim.h").read_text()
    assert "EI_1, EI_2, tau_s\n" in header  # the layout comment says where it is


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
    # Passed in any order, derive puts the library's effects first, in their ABI order.
    assert in_layout_order(effects[::-1])[:n_lib] == effects[:n_lib]
    assert [q.name for q in parameter_layout(effects[::-1])][: len(names) - 3] == names[:-3]


def test_derived_model_with_a_user_effect_keeps_the_library_indices():
    manifest = json.loads((ROOT / "generated" / "manifest.json").read_text())
    model = derive(WEROFI, library([EXAMPLES]))
    names = [q.name for q in model.params]
    assert [s.name for s in model.p] == names
    for index, row in enumerate(manifest["parameters"]):
        assert names.index(row["name"]) == index, row["name"]
    assert names[len(manifest["parameters"]) :] == USER_EXAMPLES
    assert [e.name for e in model.effects][-2:] == ["servo_slew", "tether_drag"]


def test_effect_folders_honour_the_legacy_environment_variable(tmp_path):
    from codegen.__main__ import effect_folders

    a, b = tmp_path / "a", tmp_path / "b"
    env = {"WEROFI_EXTRA_EFFECTS": f"{a}{os.pathsep}{b}"}
    assert effect_folders([b, tmp_path / "c"], env) == (a, b, tmp_path / "c")  # env first, each folder once
    assert effect_folders([], {}) == ()
