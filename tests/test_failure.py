"""Where the model fails (diagnose/analysis.py), its sentences, figures and HTML page (report/), on synthetic
records: no model."""

from __future__ import annotations

import base64
import json
import math
import re
import subprocess
import sys
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pytest

from werofi_cg.diagnose.analysis import FailureAnalysis, analyse
from werofi_cg.diagnose.floor import above_floor, below_floor, tolerance_points
from werofi_cg.diagnose.statistics import ljung_box
from werofi_cg.diagnose.turns import fit_circle
from werofi_cg.measurements.estimator import estimate_speed, find_gaps, trapezoid_weights, velocity_operator
from werofi_cg.report.figures import plots
from werofi_cg.report.html import report_sections, report_tables, write_html
from werofi_cg.report.jsonify import jsonify
from werofi_cg.report.sentences import verdict

RATE = 50.0  # Hz, a camera
SIGMA_POS = 0.001  # m of position noise


def record(
    name: str,
    x: np.ndarray,
    y: np.ndarray,
    t: np.ndarray,
    f: float,
    *,
    x_sim: np.ndarray | None = None,
    y_sim: np.ndarray | None = None,
    heading: float = 0.0,
    bias: float = 0.0,
    role: str = "identify",
    extra: np.ndarray | None = None,
    seed: int = 0,
) -> dict:
    """A record as a fit would give it: speeds of both tracks through the one estimator (DATA.md).

    The measured track is the simulated one (or ``x``, ``y``) plus white position noise, so the
    residual is what the estimator makes of that noise, plus ``extra`` [m/s] if given.
    """
    rng = np.random.default_rng(seed)
    x_sim = x if x_sim is None else x_sim
    y_sim = y if y_sim is None else y_sim
    xm, ym = x + rng.normal(0, SIGMA_POS, t.size), y + rng.normal(0, SIGMA_POS, t.size)
    v_meas, v_sim = estimate_speed(t, xm, ym), estimate_speed(t, x_sim, y_sim)
    if extra is not None:
        v_meas = v_meas + extra
    d = velocity_operator(t)
    noise = SIGMA_POS * np.sqrt(np.asarray(d.multiply(d).sum(axis=1)).ravel())
    w = trapezoid_weights(t)
    vx, vy = np.gradient(x_sim, t), np.gradient(y_sim, t)
    return {
        "name": name,
        "role": role,
        "frequency_hz": f,
        "amplitude_m": 0.085,
        "bias_rad": bias,
        "heading0_rad": heading,
        "t": t,
        "v_meas": v_meas,
        "v_sim": v_sim,
        "x": xm,
        "y": ym,
        "x_sim": x_sim,
        "y_sim": y_sim,
        "theta_sim": np.unwrap(np.arctan2(vy, vx)),
        "error_percent": float(100 * np.sum(w * np.abs(v_meas - v_sim)) / np.sum(w * v_meas)),
        "noise_floor_percent": float(100 * math.sqrt(2 / math.pi) * np.sum(w * noise) / np.sum(w * v_meas)),
        "speed_noise": noise,
    }


def straight(name: str, f: float, heading: float = 0.0, duration: float = 20.0, speed: float = 0.25, **kw) -> dict:
    """A straight swim with the symmetric fish's speed ripple at 2 f (the same in both tracks)."""
    t = np.arange(0.0, duration, 1 / RATE)
    s = speed * t + 0.03 * speed / (4 * math.pi * f) * np.sin(4 * math.pi * f * t)
    return record(name, s * math.cos(heading), s * math.sin(heading), t, f, heading=heading, **kw)


def overall(recs: list[dict]) -> tuple[float, float]:
    """Overall error and floor as the fit computes them: over the identify runs, time-weighted."""
    ident = [r for r in recs if r["role"] == "identify"]
    w = [trapezoid_weights(r["t"]) for r in ident]
    den = sum(np.sum(wi * r["v_meas"]) for wi, r in zip(w, ident))
    err = sum(np.sum(wi * np.abs(r["v_meas"] - r["v_sim"])) for wi, r in zip(w, ident))
    floor = sum(np.sum(wi * math.sqrt(2 / math.pi) * r["speed_noise"]) for wi, r in zip(w, ident))
    return float(100 * err / den), float(100 * floor / den)


@pytest.fixture(scope="module")
def noise_only() -> list[dict]:
    return [straight(f"f{f:.2f}", f, seed=k) for k, f in enumerate((1.0, 1.75, 2.5, 3.0))]


@pytest.fixture(scope="module")
def noise_analysis(noise_only: list[dict]) -> FailureAnalysis:
    return analyse(noise_only, [], *overall(noise_only))


def test_noise_only_residual_reads_as_noise(noise_analysis: FailureAnalysis) -> None:
    a = noise_analysis
    assert abs(a.overall.excess_points) < 0.25
    assert a.whiteness.combined.white and a.whiteness.combined.p > 0.05
    assert all(w.p > 0.05 for w in a.whiteness.experiments)
    assert not any(o.significant for o in a.harmonics.overall)
    assert not any(o.significant for h in a.harmonics.experiments for o in h.orders)
    assert not any(
        getattr(a.trends, k).significant for k in ("frequency_hz", "amplitude_m", "bias_rad", "heading0_rad")
    )
    assert not any(p.significant for p in a.phase_average)
    assert a.flags == ()
    text = " ".join(verdict(a))
    assert "looks like noise" in text and "Residual is white" in text
    assert "within 0.25 points of the noise floor" in text


def test_whiteness_decimation_outlasts_the_speed_estimator(noise_only: list[dict]) -> None:
    # Why the default step is one estimator window, not 0.1 s: at 0.1 s the estimator's own
    # smoothing correlates pure noise (rho ~ -0.4) and a perfect model would be called "not white".
    a = analyse(noise_only, [], *overall(noise_only), whiteness_step_s=0.1)
    assert not a.whiteness.combined.white
    assert all(w.acf[0] < -0.25 for w in a.whiteness.experiments)
    assert all(w.step_s >= 0.3 for w in analyse(noise_only, [], 1.0, 1.0).whiteness.experiments)


def test_sinusoid_at_the_beat_frequency_is_found() -> None:
    f = 2.0
    t = np.arange(0.0, 20.0, 1 / RATE)
    wiggle = 0.008 * np.cos(2 * math.pi * f * t - 0.7)  # m/s, about the speed noise std (0.0076 m/s)
    recs = [straight("asym", f, extra=wiggle, seed=11)]
    a = analyse(recs, [], recs[0]["error_percent"], recs[0]["noise_floor_percent"])
    h1 = a.harmonics.experiments[0].orders[0]
    assert h1.k == 1 and h1.significant and h1.z > 10
    assert h1.amplitude == pytest.approx(0.008, rel=0.15)
    assert h1.phase_rad == pytest.approx(0.7, abs=0.1)
    assert not any(o.significant for o in a.harmonics.experiments[0].orders[1:])
    assert not a.whiteness.combined.white
    assert a.phase_average[0].significant
    assert a.phase_average[0].amplitude == pytest.approx(0.008, rel=0.25)
    text = " ".join(verdict(a))
    assert "significant component at 1 f" in text and "left-right asymmetry" in text
    assert "Residual is not white" in text
    assert "looks like noise" not in text


def test_error_rising_with_heading_is_flagged_and_frequency_is_not() -> None:
    headings = np.linspace(-2.0, 2.0, 9)
    # Frequencies in an order uncorrelated with heading (linearly and quadratically).
    order = [0, 7, 8, 5, 2, 1, 4, 3, 6]
    rng = np.random.default_rng(5)
    recs = []
    for k, (h, j) in enumerate(zip(headings, order)):
        r = straight(f"run{k}", 1.0 + 0.25 * j, heading=float(h), duration=12.0, seed=100 + k)
        r["error_percent"] = r["noise_floor_percent"] + 1.0 + 0.6 * h + rng.normal(0, 0.05)
        recs.append(r)
    a = analyse(
        recs,
        [],
        float(np.mean([r["error_percent"] for r in recs])),
        float(np.mean([r["noise_floor_percent"] for r in recs])),
    )
    tr = a.trends
    assert tr.heading0_rad.significant and tr.heading0_rad.slope == pytest.approx(0.6, abs=0.1)
    assert abs(tr.heading0_rad.t) > 4
    assert tr.frequency_hz.varied and not tr.frequency_hz.significant
    assert not tr.amplitude_m.varied and not tr.bias_rad.varied
    text = " ".join(verdict(a))
    assert "grows with heading" in text and "water current" in text
    assert "grows with frequency" not in text and "falls with frequency" not in text
    assert "Not varied over the runs, so not tested: amplitude and bias." in text


def test_mean_residual_following_the_heading_cosine_reads_as_a_current() -> None:
    # A uniform current of 0.02 m/s toward 0.5 rad adds 0.02 cos(heading - 0.5) to the ground speed.
    recs = []
    for k, h in enumerate(np.linspace(-3.0, 3.0, 7)):
        n = int(12.0 * RATE)
        recs.append(
            straight(
                f"h{k}", 2.0, heading=float(h), duration=12.0, seed=200 + k, extra=np.full(n, 0.02 * math.cos(h - 0.5))
            )
        )
    a = analyse(recs, [], *overall(recs))
    hc = a.trends.heading_cosine
    assert hc.significant
    assert hc.amplitude == pytest.approx(0.02, rel=0.05) and hc.direction == pytest.approx(0.5, abs=0.05)
    assert "follows the cosine of the heading" in " ".join(verdict(a))


def test_turn_radius_error_against_known_circles() -> None:
    f, speed = 2.0, 0.3
    t = np.arange(0.0, 30.0, 1 / RATE)

    def circle(radius: float) -> tuple[np.ndarray, np.ndarray]:
        ang = speed * t / radius
        wig = 0.01 * np.sin(2 * math.pi * f * t)  # the head's sideways wiggle at the beat frequency
        return (radius - wig) * np.sin(ang), radius - (radius - wig) * np.cos(ang)

    (xm, ym), (xs, ys) = circle(1.5), circle(1.2)
    rec = record("turn", xm, ym, t, f, x_sim=xs, y_sim=ys, bias=0.47, role="validate", seed=2)
    a = analyse([rec], ["c_s"], rec["error_percent"], rec["noise_floor_percent"])
    (tr,) = a.turns
    assert tr.radius_meas_m == pytest.approx(1.5, rel=0.01)
    assert tr.radius_sim_m == pytest.approx(1.2, rel=0.01)
    assert tr.radius_error_percent == pytest.approx(-20.0, abs=1.0)
    assert tr.heading_rate_meas == pytest.approx(speed / 1.5, rel=0.03)
    assert tr.heading_rate_error_percent == pytest.approx(25.0, abs=2.0)
    assert tr.heading_rate_sim_body == pytest.approx(speed / 1.2, rel=0.03)
    text = " ".join(verdict(a))
    assert "turns more tightly than the fish" in text and "-20" in text
    assert "On a bound: c_s." in text
    assert "turns" in a.flags


def test_circle_fit_on_a_short_arc() -> None:
    ang = np.linspace(0.3, 1.1, 200)
    x, y = 2.0 + 3.0 * np.cos(ang), -1.0 + 3.0 * np.sin(ang)
    assert fit_circle(x, y) == pytest.approx((2.0, -1.0, 3.0), abs=1e-6)


def test_ljung_box_on_white_and_on_correlated_series() -> None:
    rng = np.random.default_rng(0)
    e = rng.normal(size=2000)
    assert ljung_box(e, 10)[1] > 0.05
    assert ljung_box(np.convolve(e, np.ones(3), "valid"), 10)[1] < 1e-6


def test_html_page_is_one_self_contained_file(
    tmp_path: Path, noise_only: list[dict], noise_analysis: FailureAnalysis
) -> None:
    figs = plots(noise_analysis, noise_only, tmp_path / "figs")
    assert figs and all(p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" for p in figs)
    sections = report_sections(noise_analysis, figs)
    out = tmp_path / "page"
    out.mkdir()
    write_html(out / "failure.html", "Where the model fails", sections, report_tables(noise_analysis))
    assert [p.name for p in out.iterdir()] == ["failure.html"]  # no temporary file left behind
    text = (out / "failure.html").read_text(encoding="utf-8")
    for heading, _, _ in sections:
        assert f">{heading.replace(chr(39), '&#x27;')}</h2>" in text
    images = re.findall(r'src="data:image/png;base64,([A-Za-z0-9+/=]+)"', text)
    assert len(images) == len(figs)
    assert base64.b64decode(images[0])[:4] == b"\x89PNG"
    assert "http" not in text.lower()
    assert not re.search(r'(src|href)="(?!data:|#)', text)
    assert "<table>" in text and "Nothing in these tests points to a missing effect" in text


def test_html_refuses_a_missing_figure_and_leaves_no_file(tmp_path: Path) -> None:
    with pytest.raises(FileNotFoundError, match="nope.png"):
        write_html(tmp_path / "x.html", "t", [("A", ["a < b & c"], [tmp_path / "nope.png"])])
    assert list(tmp_path.iterdir()) == []
    write_html(tmp_path / "x.html", "t <1>", [("A", ["a < b & c"], [])], {"T": [["h"], ["1"]]})
    text = (tmp_path / "x.html").read_text()
    assert "a &lt; b &amp; c" in text and "t &lt;1&gt;" in text and "<caption>T</caption>" in text


def test_analysis_is_strict_json(noise_analysis: FailureAnalysis) -> None:
    doc = jsonify(noise_analysis)
    text = json.dumps(doc, allow_nan=False)
    assert json.loads(text) == doc


def test_bad_records_are_refused_with_the_key(noise_only: list[dict]) -> None:
    rec = dict(noise_only[0])
    rec["v_sim"] = rec["v_sim"][:-1]
    with pytest.raises(ValueError, match=r"f1.00: v_sim has"):
        analyse([rec], [], 1.0, 1.0)
    rec = dict(noise_only[0])
    del rec["speed_noise"]
    with pytest.raises(ValueError, match="missing speed_noise"):
        analyse([rec], [], 1.0, 1.0)


def test_unknown_amplitude_is_left_out_of_its_trend(tmp_path: Path, noise_only: list[dict]) -> None:
    # A CPG set by gamma has no amplitude_m (DATA.md): NaN or None, accepted and not tested.
    recs = [dict(r, amplitude_m=v) for r, v in zip(noise_only, (float("nan"), None, 0.07, 0.085))]
    a = analyse(recs, [], 1.0, 1.0)
    assert a.trends.amplitude_m.n == 2 and a.experiments[0].amplitude_m is None
    json.dumps(jsonify(a), allow_nan=False)
    assert plots(a, recs, tmp_path)


def test_gaps_are_shown_where_a_track_has_them(tmp_path: Path) -> None:
    # A track with 1.5 s missing: its row, its sentence and the residual figure name the gap; runs
    # without gaps keep their JSON as it was (no "gaps" key).
    t = np.arange(0.0, 20.0, 1 / RATE)
    t = t[(t < 8.0) | (t > 9.5)]
    s = 0.25 * t
    gapped = record("gapped", s, 0 * s, t, 2.0, seed=3) | {"gaps": find_gaps(t), "t0_s": 0.5}
    recs = [gapped, straight("plain", 1.5, seed=4)]
    a = analyse(recs, [], *overall(recs))
    ((g0, g1),) = a.experiments[0].gaps
    assert 7.4 < g0 < g1 < 9.1  # since the CPG start: t0_s is subtracted from the gaps as from t
    assert a.experiments[1].gaps is None
    rows = jsonify(a)["experiments"]
    assert "gaps" in rows[0] and "gaps" not in rows[1]
    assert "Gaps in the track" in " ".join(verdict(a)) and "gapped (1," in " ".join(verdict(a))
    assert report_tables(a)["Error against the noise floor"][0][-1] == "gaps [s]"
    assert plots(a, recs, tmp_path)


def test_one_rule_for_the_noise_floor() -> None:
    # max(0.25 points, 5% of the floor): both old thresholds, one rule.
    assert tolerance_points(2.0) == 0.25 and tolerance_points(10.0) == pytest.approx(0.5)
    assert above_floor(2.3, 2.0) and not above_floor(2.2, 2.0)
    assert above_floor(10.6, 10.0) and not above_floor(10.4, 10.0)
    assert below_floor(9.4, 10.0) and not below_floor(9.6, 10.0)


def test_jsonify_order_numpy_and_omitted_parts() -> None:
    @dataclass(frozen=True)
    class Part:
        b: float
        a: np.ndarray
        n: np.int64
        flag: np.bool_
        renamed: float = field(default=1.0, metadata={"json_key": "F"})
        skipped: str | None = field(default=None, metadata={"json_omit": "none"})
        with_p: float | None = field(default=None, metadata={"json_omit": "p"})
        p: float | None = None

    got = jsonify(Part(float("nan"), np.array([1.0, np.inf]), np.int64(3), np.bool_(True)))
    assert list(got) == ["b", "a", "n", "flag", "F", "p"]
    assert got == {"b": None, "a": [1.0, None], "n": 3, "flag": True, "F": 1.0, "p": None}
    assert type(got["n"]) is int and type(got["flag"]) is bool
    assert jsonify(Part(0.0, np.zeros(0), 0, False, skipped="why", p=0.5, with_p=2.0))["with_p"] == 2.0
    assert list(jsonify({"z": (1, 2), 3: "x"})) == ["z", "3"]


def test_no_casadi_import() -> None:
    modules = ", ".join(
        f"werofi_cg.{m}"
        for m in (
            "diagnose.analysis",
            "diagnose.record",
            "report.diagnosis_report",
            "report.figures",
            "report.html",
            "report.sentences",
        )
    )
    code = f"import sys, {modules}; assert 'casadi' not in sys.modules, 'casadi imported'"
    subprocess.run([sys.executable, "-c", code], check=True)
