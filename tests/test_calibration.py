"""[calibration]: a homography from four or more pairs (OpenCV), or a scale; degenerate maps refused."""

import numpy as np
import pytest

from werofi_cg.measurements.calibration import parse_calibration
from werofi_cg.measurements.errors import DataError
from werofi_cg.measurements.tracking_synth import apply

# Metres -> pixels of an overhead camera slightly tilted: v points down the image (y up the pool),
# so the map reverses orientation, and the perspective row is not (0, 0, 1).
TO_IMAGE = np.array([[380.0, 12.0, 960.0], [-8.0, -372.0, 540.0], [0.01, -0.02, 1.0]])
POOL = np.array([[-2.0, -1.5], [2.0, -1.5], [2.0, 1.5], [-2.0, 1.5]])


def table(world, image=None):
    image = apply(TO_IMAGE, np.asarray(world, float)) if image is None else image
    return {"image_points_px": np.asarray(image).tolist(), "world_points_m": np.asarray(world, float).tolist()}


def test_four_pairs_give_the_homography_exactly_and_orientation_may_reverse():
    cal = parse_calibration(table(POOL), "m.toml")
    assert cal.kind == "homography" and cal.pairs == 4
    assert cal.max_error_m < 1e-6  # OpenCV refines to ~1e-7 m, far below any camera
    inside = np.random.default_rng(0).uniform((-1.9, -1.4), (1.9, 1.4), size=(200, 2))
    np.testing.assert_allclose(cal.to_world(apply(TO_IMAGE, inside)), inside, atol=1e-6)
    # The image's v points down: the map from pixels to the pool turns the other way round. Valid.
    jac = np.linalg.inv(TO_IMAGE[:2, :2])
    assert np.linalg.det(jac) < 0
    assert not cal.outside(apply(TO_IMAGE, inside)).any()
    assert cal.outside(apply(TO_IMAGE, np.array([[3.0, 0.0], [0.0, -2.0]]))).all()


def test_more_pairs_are_fitted_in_least_squares_and_the_error_is_reported():
    rng = np.random.default_rng(1)
    world = np.array([[x, y] for x in (-2.0, 0.0, 2.0) for y in (-1.5, 0.0, 1.5)])  # a 3 x 3 grid: lines of three
    image = apply(TO_IMAGE, world) + rng.normal(0.0, 0.5, size=(9, 2))  # half a pixel of clicking
    cal = parse_calibration(table(world, image), "m.toml")
    assert cal.pairs == 9
    # Half a pixel is ~1.3 mm at 380 px/m; the fit leaves less than that (8 of 18 numbers are fitted).
    assert 2e-4 < cal.rms_error_m < 1.5e-3
    assert not cal.warnings


def test_a_mistyped_pair_warns():
    world = np.array([[x, y] for x in (-2.0, 0.0, 2.0) for y in (-1.5, 1.5)])
    image = apply(TO_IMAGE, world)
    image[2] += (30.0, 0.0)  # 8 cm
    cal = parse_calibration(table(world, image), "m.toml")
    assert cal.max_error_m > 0.01 and "mistyped" in cal.warnings[0]


@pytest.mark.parametrize(
    ("world", "message"),
    [
        (POOL[:3], "3 point pairs; expected four or more"),
        ([[0, 0], [2.5, 0], [5, 0], [0, 4]], "lie on one line"),
        ([[0, 0], [1, 0], [2, 0], [3, 0], [4, 0.001], [5, 0]], "no four of the 6 pairs"),
        ([[0, 0], [5, 0], [5, 0], [0, 4]], "the same point"),
    ],
)
def test_too_few_or_degenerate_pairs_are_refused(world, message):
    with pytest.raises(DataError, match=message):
        parse_calibration(table(world), "m.toml")


def test_a_map_folding_the_pool_through_the_horizon_is_refused():
    # The image's corners in a crossed order: the only homography through them puts its
    # vanishing line across the pool.
    image = apply(TO_IMAGE, POOL)[[0, 1, 3, 2]]
    with pytest.raises(DataError, match="folds the pool through the horizon"):
        parse_calibration(table(POOL, image), "m.toml")


def test_pixels_beyond_the_horizon_are_flagged():
    cal = parse_calibration(table(POOL), "m.toml")
    # The vanishing line of TO_IMAGE's inverse: image points whose w changes sign.
    h = cal.matrix
    u = np.array([0.0, 5000.0])
    on_line = -(h[2, 0] * u + h[2, 2]) / h[2, 1]
    far = np.column_stack([u, on_line + np.sign(h[2, 1]) * -1e4 * cal.side])
    near = apply(TO_IMAGE, POOL)
    assert cal.beyond_horizon(far).all() and not cal.beyond_horizon(near).any()


@pytest.mark.parametrize("axis", ["up", "down"])
def test_the_scale_form(axis):
    cal = parse_calibration({"metres_per_pixel": 0.0025, "origin_px": [960, 540], "y_axis": axis}, "m.toml")
    got = cal.to_world(np.array([[960.0 + 400, 540.0 - 200]]))[0]
    np.testing.assert_allclose(got, [1.0, 0.5 if axis == "up" else -0.5])
    assert cal.rms_error_m is None and not cal.outside(np.array([[1e5, 1e5]])).any()


@pytest.mark.parametrize(
    ("raw", "message"),
    [
        ({"image_points_px": [[0, 0]] * 4}, "key 'world_points_m': missing"),
        ({**table(POOL), "metres_per_pixel": 0.002}, "both point pairs and metres_per_pixel"),
        ({"metres_per_pixel": 0.002, "origin_px": [0, 0]}, "key 'y_axis': missing"),
        ({"metres_per_pixel": 2.5, "origin_px": [0, 0], "y_axis": "up"}, "metres per pixel in"),
        ({"metres_per_pixel": 0.002, "origin_px": [0, 0], "y_axis": "left"}, 'expected "up"'),
        ({"image_points_px": "corners", "world_points_m": []}, "list of \\[u, v\\] pairs"),
        ({"focal": 3}, "unknown key"),
    ],
)
def test_malformed_tables_name_the_key(raw, message):
    with pytest.raises(DataError, match=message):
        parse_calibration(raw, "m.toml")
