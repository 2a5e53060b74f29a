"""Tracking tools' files read through movement: pixels, confidences and garbage frames back to metres.

A synthetic set in metres (a tail tip beside the marker) is written as DeepLabCut, SLEAP and
LightningPose files through a known homography, with 5% garbage frames (a random pixel at a low
confidence) per keypoint; read back, every kept sample is the source's to within the calibration's
error, every garbage frame is dropped, and a point's bad frame costs only that point's sample.
"""

import shutil

import numpy as np
import pytest
from tracking_sets import TO_IMAGE, metres_set, tracked_set

from werofi_cg.cli import dataset as dataset_cli
from werofi_cg.cli.common import run
from werofi_cg.measurements.dataset import DataError, load_dataset
from werofi_cg.measurements.tracking_synth import GARBAGE, apply

FORMATS = ["deeplabcut", "sleap", "lightning-pose"]


@pytest.fixture(scope="module")
def source(tmp_path_factory):
    return metres_set(tmp_path_factory.mktemp("metres") / "set")


@pytest.fixture(scope="module")
def tracked(source, tmp_path_factory):
    return {fmt: tracked_set(source, tmp_path_factory.mktemp(fmt) / "set", fmt, seed=7) for fmt in FORMATS}


def _at(source_e, t):
    idx = np.searchsorted(source_e.t, t)
    assert np.allclose(source_e.t[idx], t)
    return idx


@pytest.mark.parametrize("fmt", FORMATS)
def test_kept_samples_are_the_source_metres_within_the_calibration_error(source, tracked, fmt):
    src, got = load_dataset(source), load_dataset(tracked[fmt])
    assert got.calibration.pairs == 4 and got.calibration.max_error_m < 1e-6
    for e0, e in zip(src.experiments, got.experiments, strict=True):
        idx = _at(e0, e.t)
        # SLEAP's analysis file holds float32 pixels: ~1e-4 px, a few 1e-7 m at 380 px/m.
        tol = 1e-6 + 10 * got.calibration.max_error_m
        assert np.max(np.hypot(e.x - e0.x[idx], e.y - e0.y[idx])) < tol
        tip, tip0 = e.points["tail_tip"], e0.points["tail_tip"][idx]
        seen = ~np.isnan(tip[:, 0])
        assert np.max(np.hypot(*(tip[seen] - tip0[seen]).T)) < tol
        r = e.reading
        # 5% garbage per keypoint, all of it below min_confidence = 0.9 and none of the good frames.
        assert r.frames == e0.t.size and r.kept == e.t.size
        assert 0.02 * r.frames < r.dropped_confidence < 0.1 * r.frames
        (pt,) = r.points
        assert pt.low_confidence == int(np.sum(~seen)) > 0 and pt.kept == int(seen.sum())
        # A point's garbage frame drops that point only: the marker is there.
        assert np.all(np.isfinite(e.x[~seen]))
        assert e.frequency_hz == e0.frequency_hz and e.heading0_rad == e0.heading0_rad


def test_without_min_confidence_the_garbage_is_read_as_data(source, tracked, tmp_path):
    folder = tmp_path / "set"
    shutil.copytree(tracked["deeplabcut"], folder)
    text = (folder / "dataset.toml").read_text().replace("min_confidence = 0.9\n", "")
    (folder / "dataset.toml").write_text(text)
    e = load_dataset(folder).experiments[0]
    e0 = load_dataset(source).experiments[0]
    assert e.t.size == e0.t.size
    assert np.max(np.hypot(e.x - e0.x, e.y - e0.y)) > 0.5  # random pixels: metres off


def test_several_animals_need_individual(source, tmp_path):
    folder = tracked_set(source, tmp_path / "multi", "deeplabcut", others=1)
    e = load_dataset(folder).experiments[0]  # individual = "fish" in the manifest
    e0 = load_dataset(source).experiments[0]
    np.testing.assert_allclose(e.x, e0.x[_at(e0, e.t)], atol=1e-6)
    text = (folder / "dataset.toml").read_text()
    (folder / "dataset.toml").write_text(text.replace('individual = "fish"\n', ""))
    with pytest.raises(DataError, match="holds 2 animals or tracks .*'fish', 'other1'.*expected individual"):
        load_dataset(folder)


def test_pixels_csv_with_frames_or_times(source, tmp_path):
    e0 = load_dataset(source).experiments[0]
    uv, tip = apply(TO_IMAGE, np.column_stack([e0.x, e0.y])).tolist(), apply(TO_IMAGE, e0.points["tail_tip"]).tolist()
    conf = np.where(np.arange(e0.t.size) % 10 == 3, 0.2, 0.99)  # every 10th frame low
    rows = ["frame,u,v,confidence,tail_u,tail_v"]
    rows += [f"{k},{a!r},{b!r},{c},{p!r},{q!r}" for k, ((a, b), c, (p, q)) in enumerate(zip(uv, conf, tip))]
    rows[5] = rows[5].rsplit(",", 2)[0] + ",,"  # the tip lost in one frame
    folder = tmp_path / "px"
    shutil.copytree(source, folder)
    (folder / "cam.csv").write_text("\n".join(rows) + "\n")
    text = (folder / "dataset.toml").read_text()
    text = text.replace(
        'file = "f2.00.csv"',
        'file = "cam.csv"\nformat = "pixels-csv"\nmin_confidence = 0.5\nkeypoints = { tail_tip = "tail" }',
    )
    calibration = '[calibration]\nmetres_per_pixel = 0.0025\norigin_px = [960, 540]\ny_axis = "up"\n\n[points]'
    (folder / "dataset.toml").write_text(text.replace("[points]", calibration))
    # The scale form is no homography: TO_IMAGE's perspective makes metres of another size. What
    # matters here is that the frames, the drops and the points are read as written.
    e = load_dataset(folder).experiments[0]
    assert e.reading.dropped_confidence == int(np.sum(conf < 0.5))
    assert e.reading.points[0].lost == 1
    kept = conf >= 0.5
    np.testing.assert_allclose(e.t, e0.t[kept])
    uv = np.array(uv)
    np.testing.assert_allclose(e.x, (uv[kept, 0] - 960) * 0.0025)
    np.testing.assert_allclose(e.y, (540 - uv[kept, 1]) * 0.0025)
    # The same rows with times instead of frame numbers: read as they are, no sample_rate_hz needed.
    timed = ["t" + rows[0][len("frame") :]] + [f"{float(t)!r}{r[r.index(',') :]}" for t, r in zip(e0.t, rows[1:])]
    (folder / "cam.csv").write_text("\n".join(timed) + "\n")
    text = (folder / "dataset.toml").read_text().replace("sample_rate_hz = 50.0\n", "")
    (folder / "dataset.toml").write_text(text)
    np.testing.assert_allclose(load_dataset(folder).experiments[0].t, e0.t[kept])  # its own times, no rate


def test_dataset_check_says_what_it_dropped(tracked, capsys):
    folder = tracked["deeplabcut"]
    before = sorted(p.name for p in folder.iterdir())
    assert run(dataset_cli.main, ["check", str(folder)]) == 0
    out = capsys.readouterr().out
    data = load_dataset(folder)
    for e in data.experiments:
        r = e.reading
        assert f"run {e.name} (" in out
        assert f"{r.frames} frames, kept {r.kept}; dropped {r.dropped_confidence} below min_confidence" in out
        assert f"point tail_tip: kept {r.points[0].kept} of the marker's {r.kept}" in out
    assert "homography from 4 point pairs, reprojection error rms" in out
    assert sorted(p.name for p in folder.iterdir()) == before  # it writes nothing


def test_the_missing_extra_is_one_line_naming_it(tracked, monkeypatch):
    import importlib

    real = importlib.import_module

    def without_movement(name, *args):
        if name == "movement":
            raise ImportError("No module named 'movement'")
        return real(name, *args)

    monkeypatch.setattr(importlib, "import_module", without_movement)
    with pytest.raises(
        DataError,
        match=r"key 'format': reading DeepLabCut files needs movement: install the "
        r"\[tracking\] extra \(pip install 'werofi_cg\[tracking\]'\)",
    ):
        load_dataset(tracked["deeplabcut"])


def test_garbage_confidences_are_below_the_threshold_the_sets_use():
    # The synthetic files' premise: garbage and good frames are told apart by the threshold.
    from werofi_cg.measurements.tracking_synth import GOOD, MIN_CONFIDENCE

    assert GARBAGE[1] < MIN_CONFIDENCE <= GOOD[0]


def _calibrate_on(folder, corners):
    text = (folder / "dataset.toml").read_text()
    start, end = text.index("image_points_px = "), text.index("\n\n[points]")
    pairs = f"image_points_px = {apply(TO_IMAGE, corners).tolist()}\nworld_points_m = {corners.tolist()}"
    (folder / "dataset.toml").write_text(text[:start] + pairs + text[end:])


def test_tracks_leaving_the_calibrated_polygon_warn_and_pixels_beyond_its_horizon_are_refused(tracked, tmp_path):
    folder = tmp_path / "set"
    shutil.copytree(tracked["deeplabcut"], folder)
    reference = load_dataset(folder).experiments[0]
    # The same homography from four points around the pool's middle only: the fish swims out of them.
    _calibrate_on(folder, np.array([[-0.2, -0.2], [0.2, -0.2], [0.2, 0.2], [-0.2, 0.2]]))
    data = load_dataset(folder)
    e = data.experiments[0]
    assert e.reading.outside_calibration > 0
    assert any("lie outside [calibration]'s points" in w for w in data.warnings)
    np.testing.assert_allclose(e.x, reference.x, atol=1e-5)  # extrapolated, by the same map
    # A kept frame whose pixel lies beyond the map's vanishing line is no point of the pool.
    h = data.calibration.matrix
    v = -(h[2, 0] * 100.0 + h[2, 2]) / h[2, 1] - 50.0 * np.sign(h[2, 1]) * data.calibration.side
    path = folder / "f2.00.csv"
    lines = path.read_text().splitlines()
    cells = lines[10].split(",")
    cells[1:4] = ["100.0", repr(float(v)), "0.99"]  # frame 7 (after 3 header lines), confident
    lines[10] = ",".join(cells)
    path.write_text("\n".join(lines) + "\n")
    with pytest.raises(DataError, match="f2.00.csv frame 7: pixel .* lies beyond the horizon"):
        load_dataset(folder)
