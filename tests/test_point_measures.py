"""fit.json's measures of a tracked point: the relative-position error and the world-frame amplitude."""

import numpy as np
import pytest

from werofi_cg.measurements.point_measures import lateral_amplitude, rms_error, travel_normal
from werofi_cg.model.points import BodyPoint, point_tracks
from werofi_cg.model.simulation import simulate


def circling(t, radius=1.5, speed=0.2, f=2.0, amplitude=0.05, trail=0.4):
    """A marker on a circle and a point trailing it, swinging across the path by ``amplitude``."""
    phi = speed * t / radius
    marker = radius * np.column_stack([np.cos(phi), np.sin(phi)])
    ahead = np.column_stack([-np.sin(phi), np.cos(phi)])
    normal = np.column_stack([-ahead[:, 1], ahead[:, 0]])
    swing = amplitude * np.sin(2 * np.pi * f * t)
    return marker, marker - trail * ahead + swing[:, None] * normal


def test_a_turn_has_an_amplitude_too_and_it_is_the_swing():
    t = np.arange(0, 20, 0.02)
    marker, point = circling(t)
    n = travel_normal(t, marker, 2.0)
    assert lateral_amplitude(t, point - marker, n) == pytest.approx(0.05, rel=0.01)
    # Lost samples of the point do not matter, nor does the first half.
    lost = point.copy()
    lost[::7] = np.nan
    lost[: t.size // 2] = 10.0
    assert lateral_amplitude(t, lost - marker, n) == pytest.approx(0.05, rel=0.01)


def test_rms_error_is_the_relative_path_error():
    t = np.arange(0, 10, 0.02)
    marker, point = circling(t)
    shifted = point + np.array([0.003, -0.004])
    shifted[5] = np.nan
    assert rms_error(shifted - marker, point - marker) == pytest.approx(0.005)


def test_the_world_amplitude_of_the_tail_tip_is_about_60_percent_of_the_head_frames(model):
    # docs/model.md (Actuation): the head's recoil takes about 40% off the tip's excursion.
    s = simulate(frequency=2.0, amplitude=0.085, bias=0.0, duration=20.0, rate=50.0, step=1 / 300)
    tip = point_tracks(model, s.states, s.p, [BodyPoint("tip", 3, (0.1355, 0.0))])[:, 0]
    marker = np.column_stack([s.x, s.y])
    world = lateral_amplitude(s.t, tip - marker, travel_normal(s.t, marker, 2.0))
    head_frame = np.asarray(model.function("shape").map(s.t.size)(s.states.T, s.p)[2])[1, s.t >= 10]
    ratio = world / (np.ptp(head_frame) / 2)
    assert 0.5 < ratio < 0.7
