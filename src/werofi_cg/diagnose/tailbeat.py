"""The residual against the tail beat: its average over the beat phase, its harmonics k f.

Pure numpy and scipy. Notation as in statistics.py; phase = frac(t f), 0 at the CPG start.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy import stats

from werofi_cg.diagnose.statistics import OPTIONAL, STARTUP_S, segment

PHASE_BINS = 20
PHASE_P = 1e-3
PHASE_FLIPS = 4000  # sign-flip resamples: the smallest p is 1 / 4001, below PHASE_P
HARMONIC_ORDERS = (1, 2, 3, 4, 5, 6)
HARMONIC_P = 1e-3  # six orders times several experiments: keep false alarms rare
NOISE_BINS = 12  # non-harmonic frequencies per harmonic for its noise level
MIN_NOISE_BINS = 4

TESTED = {"json_omit": "p"}  # the test's numbers exist only where it ran (report/jsonify.py)


@dataclass(frozen=True, eq=False)
class PhaseAverage:
    """One experiment's residual over the beat phase (``phase_average``).

    Skipped before any curve (``skipped`` only), or after the curve when too few bins hold
    samples (curve and ``skipped``); otherwise curve and test.
    """

    name: str
    phase: np.ndarray | None = field(default=None, metadata=OPTIONAL)  # bin centres
    mean: np.ndarray | None = field(default=None, metadata=OPTIONAL)  # per bin [m/s]; NaN where empty
    se: np.ndarray | None = field(default=None, metadata=OPTIONAL)  # per bin; NaN where < 2 cycles
    cycles: int | None = field(default=None, metadata=OPTIONAL)
    bins_used: int | None = field(default=None, metadata=OPTIONAL)
    amplitude: float | None = field(default=None, metadata=TESTED)  # half peak-to-peak [m/s]
    rms: float | None = field(default=None, metadata=TESTED)
    noise: float | None = field(default=None, metadata=TESTED)
    ratio: float | None = field(default=None, metadata=TESTED)  # rms / noise
    p: float | None = field(default=None, metadata=OPTIONAL)
    significant: bool = field(default=False, metadata=TESTED)  # p < PHASE_P
    skipped: str | None = field(default=None, metadata=OPTIONAL)


def phase_average(t: np.ndarray, r: np.ndarray, f: float, bins: int = PHASE_BINS, *, name: str = "") -> PhaseAverage:
    """The residual averaged over the tail-beat phase, and how far it stands out from noise.

    Each cycle's mean is removed first (slow settling is no tail-beat effect); each
    cycle's bin means are then averaged over the cycles into the curve m_b, and their
    scatter over the cycles gives each bin's standard error se_b (for the plot).

    The statistic is the curve's rms about its mean. Its noise level comes from a
    sign-flip test: under noise alone each cycle's deviation vector is as likely negated,
    so the curve is recomputed PHASE_FLIPS times with random signs per cycle (seeded, so
    the analysis is reproducible). Cycles, not bins, are the independent units: the speed
    estimator's 0.3 s smoothing correlates neighbouring bins, and a chi-square over the
    bins would be far too eager. noise = rms of the flipped curves' rms; p = the share
    of flipped curves at least as large (plus one, over PHASE_FLIPS + 1).

    Over 60 lines: most of it is this docstring; the test is one sequence of steps.
    """
    mask, first, cycles = segment(t, f)
    if cycles < 3:
        return PhaseAverage(name, skipped=f"fewer than 3 whole beat cycles after the {STARTUP_S:g} s start-up")
    ts, rs = t[mask], r[mask]
    c = np.clip(np.floor(ts * f + 1e-9).astype(int) - first, 0, cycles - 1)
    b = np.clip(np.floor(((ts * f) % 1.0) * bins).astype(int), 0, bins - 1)
    cyc_mean = np.bincount(c, rs, cycles) / np.maximum(np.bincount(c, minlength=cycles), 1)
    idx = c * bins + b
    cnt = np.bincount(idx, minlength=cycles * bins).reshape(cycles, bins)
    tot = np.bincount(idx, rs - cyc_mean[c], cycles * bins).reshape(cycles, bins)
    have = cnt > 0
    m = np.where(have, tot / np.maximum(cnt, 1), 0.0)  # (cycles, bins); 0 where a cycle has no sample
    n_b = have.sum(axis=0)
    ok = n_b >= 2
    mean = np.where(n_b > 0, m.sum(axis=0) / np.maximum(n_b, 1), np.nan)
    var = np.where(ok, ((m - mean) ** 2 * have).sum(axis=0) / np.maximum(n_b - 1, 1), np.nan)
    se = np.sqrt(var / np.maximum(n_b, 1))
    curve = {
        "phase": (np.arange(bins) + 0.5) / bins,
        "mean": mean,
        "se": np.where(ok, se, np.nan),
        "cycles": cycles,
        "bins_used": int(ok.sum()),
    }
    if ok.sum() < 3:
        return PhaseAverage(name, **curve, skipped="fewer than 3 phase bins hold samples from two or more cycles")

    def rms_of(curves: np.ndarray) -> np.ndarray:
        dev = curves[..., ok] - curves[..., ok].mean(axis=-1, keepdims=True)
        return np.sqrt(np.mean(dev**2, axis=-1))

    signs = np.random.default_rng(0).choice([-1.0, 1.0], size=(PHASE_FLIPS, cycles))
    flipped = (signs @ m) / np.maximum(n_b, 1)
    s_obs, s_null = float(rms_of(mean)), rms_of(flipped)
    noise = float(np.sqrt(np.mean(s_null**2)))
    p = float((1 + np.sum(s_null >= s_obs)) / (1 + PHASE_FLIPS))
    return PhaseAverage(
        name,
        **curve,
        amplitude=float((mean[ok].max() - mean[ok].min()) / 2),
        rms=s_obs,
        noise=noise,
        ratio=s_obs / noise if noise > 0 else None,
        p=p,
        significant=bool(p < PHASE_P),
    )


@dataclass(frozen=True)
class HarmonicOrder:
    """The residual's component at k f: r ~ amplitude cos(2 pi k f t - phase_rad) (``harmonics``)."""

    k: int
    frequency_hz: float
    amplitude: float | None = None  # [m/s]
    phase_rad: float | None = None
    noise: float | None = None  # the noise's rms coefficient sigma
    z: float | None = None  # amplitude / noise
    p: float | None = None
    significant: bool = False  # p < HARMONIC_P
    noise_bins: int = 0
    skipped: str | None = field(default=None, metadata=OPTIONAL)


@dataclass(frozen=True)
class Harmonics:
    """One experiment's harmonics (``harmonics``); a skipped experiment has no orders."""

    name: str
    cycles: int | None = field(default=None, metadata=OPTIONAL)
    duration_s: float | None = field(default=None, metadata=OPTIONAL)
    skipped: str | None = field(default=None, metadata=OPTIONAL)
    orders: tuple[HarmonicOrder, ...] = ()


def _coefficients(ts: np.ndarray, rs: np.ndarray, nu: float) -> tuple[float, float]:
    """cos and sin coefficients at nu, fitted with a line: slow settling would otherwise leak into low orders."""
    tc = ts - ts.mean()
    w = 2 * math.pi * nu * ts
    design = np.column_stack([np.ones_like(ts), tc, np.cos(w), np.sin(w)])
    beta, *_ = np.linalg.lstsq(design, rs, rcond=None)
    return float(beta[2]), float(beta[3])


def harmonics(
    t: np.ndarray, r: np.ndarray, f: float, orders: tuple[int, ...] = HARMONIC_ORDERS, *, name: str = ""
) -> Harmonics:
    """The residual's components at harmonics k f and their significance against noise.

    Least-squares fit of [1, t, cos 2 pi nu t, sin 2 pi nu t] on the segment at nu = k f;
    the noise level sigma is the rms coefficient at the NOISE_BINS nearest non-harmonic
    grid frequencies m / T (T = C / f, m not a multiple of C), so coloured noise (the speed
    estimator's smoothing) is measured where it acts. z = A / sigma; under noise alone
    z^2 / 2 ~ F(2, 2 NOISE_BINS), which gives p.
    """
    mask, _, cycles = segment(t, f)
    if cycles < 2:
        return Harmonics(name, skipped=f"fewer than 2 whole beat cycles after the {STARTUP_S:g} s start-up")
    ts, rs = t[mask], r[mask]
    if ts.size < 8:
        return Harmonics(name, skipped="fewer than 8 samples after the start-up")
    span = cycles / f
    nyquist = 0.5 / float(np.median(np.diff(ts)))
    m_max = int(math.floor(0.95 * nyquist * span))
    candidates = np.array([m for m in range(2, m_max + 1) if m % cycles != 0])
    out = []
    for k in orders:
        nu = k * f
        if nu >= 0.95 * nyquist or candidates.size < MIN_NOISE_BINS:
            why = (
                "above the sampling's Nyquist frequency"
                if nu >= 0.95 * nyquist
                else "too few non-harmonic frequencies for a noise level"
            )
            out.append(HarmonicOrder(k, nu, skipped=why))
            continue
        near = candidates[np.argsort(np.abs(candidates - k * cycles), kind="stable")[:NOISE_BINS]]
        ab = np.array([_coefficients(ts, rs, m / span) for m in near])
        sigma = math.sqrt(float(np.mean(ab**2)))  # rms of the cos and sin coefficients
        a, b = _coefficients(ts, rs, nu)
        amp = math.hypot(a, b)
        z = p = None
        if sigma > 0:
            z = amp / sigma
            p = float(stats.f.sf(z * z / 2, 2, 2 * near.size))
        out.append(
            HarmonicOrder(k, nu, amp, math.atan2(b, a), sigma, z, p, p is not None and bool(p < HARMONIC_P), near.size)
        )
    return Harmonics(name, cycles, span, orders=tuple(out))


__all__ = [
    "HARMONIC_ORDERS",
    "HARMONIC_P",
    "PHASE_BINS",
    "PHASE_P",
    "HarmonicOrder",
    "Harmonics",
    "PhaseAverage",
    "harmonics",
    "phase_average",
]
