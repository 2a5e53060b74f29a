"""The refusal corpus of tracked data: one line, exit code 2, no traceback, nothing written.

Each case is a working data set (metres with a tail tip, or its DeepLabCut copy through a
homography) with one thing broken in its manifest or files; ``identify`` (in-process, as
``python -m`` runs it) must refuse it before any work, naming the file and the key or line.
"""

import shutil
from pathlib import Path

import numpy as np
import pytest
from test_hostile_cli import snapshot
from tracking_sets import RUNS, edit, metres_set, tracked_set

from werofi_cg.cli import dataset as dataset_cli
from werofi_cg.cli import identify
from werofi_cg.cli.common import run


@pytest.fixture(scope="module")
def bases(tmp_path_factory):
    metres = metres_set(tmp_path_factory.mktemp("m") / "set", runs=RUNS[:1])
    return {
        "metres": metres,
        "dlc": tracked_set(metres, tmp_path_factory.mktemp("d") / "set", "deeplabcut"),
        "sleap": tracked_set(metres, tmp_path_factory.mktemp("s") / "set", "sleap"),
        "multi": tracked_set(metres, tmp_path_factory.mktemp("x") / "set", "deeplabcut", others=1),
    }


def _low_confidence(folder: Path) -> None:
    path = folder / "f2.00.csv"
    lines = path.read_text().splitlines()
    rows = [line.split(",") for line in lines[3:]]
    for r in rows:
        r[3] = "0.5"  # the head's likelihood, below min_confidence = 0.9 everywhere
    path.write_text("\n".join(lines[:3] + [",".join(r) for r in rows]) + "\n")


def _extra_column(folder: Path) -> None:
    path = folder / "f2.00.csv"
    lines = path.read_text().splitlines()
    path.write_text("\n".join([lines[0] + ",fin_x,fin_y"] + [line + ",0.1,0.2" for line in lines[1:]]) + "\n")


def _drop_columns(folder: Path) -> None:
    path = folder / "f2.00.csv"
    lines = [line.split(",")[:3] for line in path.read_text().splitlines()]
    path.write_text("\n".join(",".join(cells) for cells in lines) + "\n")


def _collinear(folder: Path) -> None:
    text = (folder / "dataset.toml").read_text()
    start = text.index("world_points_m = ")
    end = text.index("\n", start)
    (folder / "dataset.toml").write_text(
        text[:start] + "world_points_m = [[0, 0], [2, 0], [4, 0], [0, 3]]" + text[end:]
    )


def _crossed(folder: Path) -> None:
    text = (folder / "dataset.toml").read_text()
    start = text.index("world_points_m = [[") + len("world_points_m = ")
    end = text.index("\n", start)
    pts = eval(text[start:end])  # noqa: S307 -- the test's own TOML list
    pts[2], pts[3] = pts[3], pts[2]
    (folder / "dataset.toml").write_text(text[:start] + repr(pts) + text[end:])


def _three_pairs(folder: Path) -> None:
    text = (folder / "dataset.toml").read_text()
    for key in ("image_points_px", "world_points_m"):
        start = text.index(f"{key} = [[") + len(f"{key} = ")
        end = text.index("\n", start)
        pts = eval(text[start:end])  # noqa: S307
        text = text[:start] + repr(pts[:3]) + text[end:]
    (folder / "dataset.toml").write_text(text)


def _no_calibration(folder: Path) -> None:
    text = (folder / "dataset.toml").read_text()
    start, end = text.index("[calibration]"), text.index("[points]")
    (folder / "dataset.toml").write_text(text[:start] + text[end:])


CASES = {
    "keypoint-not-in-file": (
        "dlc",
        lambda f: edit(f, 'keypoint = "head"', 'keypoint = "nose"'),
        "keypoint 'nose' is not in",
    ),
    "point-keypoint-not-in-file": (
        "dlc",
        lambda f: edit(f, '"kp_tail_tip"', '"tail"'),
        "key 'keypoints': keypoint 'tail' is not in f2.00.csv",
    ),
    "csv-declared-deeplabcut": (
        "metres",
        lambda f: edit(f, 'role = "identify"', 'role = "identify"\nformat = "deeplabcut"\nkeypoint = "head"'),
        "not a DeepLabCut file movement can read",
    ),
    "dlc-declared-csv": ("dlc", lambda f: edit(f, 'format = "deeplabcut"\nkeypoint = "head"\n', ""), "key 'file'"),
    "sleap-declared-deeplabcut": (
        "sleap",
        lambda f: edit(f, 'format = "sleap"', 'format = "deeplabcut"'),
        "it looks like an HDF5 file",
    ),
    "three-pairs": ("dlc", _three_pairs, "3 point pairs; expected four or more"),
    "collinear": ("dlc", _collinear, "lie on one line: a degenerate calibration"),
    "folded": ("dlc", _crossed, "folds the pool through the horizon"),
    "pixels-no-calibration": ("dlc", _no_calibration, "holds pixels, and the data set has no [calibration]"),
    "all-below-min-confidence": ("dlc", _low_confidence, "every frame of f2.00.csv is below min_confidence = 0.9"),
    "several-animals": ("multi", lambda f: edit(f, 'individual = "fish"\n', ""), "holds 2 animals or tracks"),
    "unknown-individual": ("multi", lambda f: edit(f, 'individual = "fish"', 'individual = "eel"'), "'eel' is not in"),
    "point-on-link-1": ("metres", lambda f: edit(f, "link = 3", "link = 1"), "link 1 (L1) bends"),
    "claimed-point-no-columns": (
        "metres",
        lambda f: (_drop_columns(f), edit(f, "[[experiment]]", '[[experiment]]\npoints = ["tail_tip"]')),
        "point 'tail_tip' is claimed, but the file has no columns",
    ),
    "claimed-point-no-keypoint": (
        "dlc",
        lambda f: edit(f, 'keypoints = { tail_tip = "kp_tail_tip" }\n', 'points = ["tail_tip"]\n'),
        "point 'tail_tip' is claimed, but the file has no keypoints entry",
    ),
    "keypoints-undeclared-point": (
        "dlc",
        lambda f: edit(f, "keypoints = { tail_tip", "keypoints = { fin"),
        "point 'fin' is not in [points]",
    ),
    "columns-undeclared-point": ("metres", _extra_column, "column 'fin_x' names a point 'fin' that [points] does not"),
    "keypoint-key-on-a-csv": (
        "metres",
        lambda f: edit(f, "[[experiment]]", '[[experiment]]\nkeypoint = "head"'),
        "only for tracking files",
    ),
    "unknown-format": ("dlc", lambda f: edit(f, '"deeplabcut"', '"ethovision"'), "expected one of 'csv'"),
    "no-sample-rate": ("dlc", lambda f: edit(f, "sample_rate_hz = 50.0\n", ""), "key 'sample_rate_hz': missing"),
}


@pytest.mark.parametrize("case", sorted(CASES))
def test_refused_in_one_line_with_nothing_written(bases, tmp_path, capsys, case):
    base, breaks, message = CASES[case]
    folder = tmp_path / "set"
    shutil.copytree(bases[base], folder)
    breaks(folder)
    before = snapshot(tmp_path)
    out = tmp_path / "fit"
    assert run(identify.main, [str(folder), "--out", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err, err
    assert message in err, err
    assert snapshot(tmp_path) == before and not out.exists()
    assert run(dataset_cli.main, ["check", str(folder)]) == 2  # check refuses it too, alike
    assert message in capsys.readouterr().err


def test_the_unbroken_bases_are_read(bases):
    from werofi_cg.measurements.dataset import load_dataset

    for name, folder in bases.items():
        data = load_dataset(folder)
        assert data.experiments and np.all(np.isfinite(data.experiments[0].x)), name
