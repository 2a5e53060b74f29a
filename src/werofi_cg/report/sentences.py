"""What a diagnosis says in words: the failure analysis per test, its verdict, the missing effect.

Every sentence of diagnosis.html, diagnosis.json and the terminal is made here, from the
typed results (diagnose/analysis.py, diagnose/refits.py); none of them computes anything
a test has not. "Above the noise floor" is diagnose/floor.py's one rule throughout.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from werofi_cg.diagnose.analysis import HARMONIC_ODD, VARIABLES, FailureAnalysis
from werofi_cg.diagnose.floor import above_floor, below_floor, tolerance_points
from werofi_cg.diagnose.record import Diagnosis, RankingRow
from werofi_cg.diagnose.statistics import TREND_P
from werofi_cg.diagnose.turns import TURN_AGREE_PERCENT

HINTS = {
    "frequency_hz": "an effect that depends on the beat frequency",
    "amplitude_m": "an effect that depends on the tail amplitude",
    "bias_rad": "an effect that depends on the turn bias and its sign",
    "heading0_rad": "a heading-dependent effect such as a water current",
}
NOTHING_MISSED = "Nothing in these tests points to a missing effect: the remaining error looks like noise."


@dataclass(frozen=True)
class FailureSentences:
    """The sentences of each test, in the order of the page (and of diagnosis.json)."""

    error: list[str]
    trends: list[str]
    harmonics: list[str]
    whiteness: list[str]
    turns: list[str]
    at_bound: list[str]

    def all(self) -> list[str]:
        return [*self.error, *self.trends, *self.harmonics, *self.whiteness, *self.turns, *self.at_bound]


def _join(words: list[str], conjunction: str = "or") -> str:
    """'a', 'a or b', 'a, b or c'."""
    return words[0] if len(words) == 1 else ", ".join(words[:-1]) + f" {conjunction} " + words[-1]


def error_sentences(a: FailureAnalysis) -> list[str]:
    """The error against the floor: overall, held-out against identification runs, the worst run."""
    o = a.overall
    err, floor, exc = o.error_percent, o.noise_floor_percent, o.excess_points
    tol = tolerance_points(floor)
    if above_floor(err, floor):
        out = [
            f"The model's error ({err:.2f}%) is {exc:.2f} points above the noise floor ({floor:.2f}%): "
            "it misses something."
        ]
    elif below_floor(err, floor):
        out = [
            f"The model's error ({err:.2f}%) is {-exc:.2f} points below the noise floor ({floor:.2f}%): "
            "the noise floor may be overestimated, or the fit follows the noise."
        ]
    else:
        out = [
            f"The model's error ({err:.2f}%) is within {tol:.2g} points of the noise floor "
            f"({floor:.2f}%, difference {exc:+.2f}): about what the measurement noise alone gives."
        ]
    ex = a.experiments
    roles = {role: [e.excess_points for e in ex if e.role == role] for role in ("identify", "validate")}
    if roles["identify"] and roles["validate"]:
        vi, vv = float(np.mean(roles["identify"])), float(np.mean(roles["validate"]))
        # The same tolerance as for the floor: a difference of excesses smaller than it is not read.
        if vv > vi + tol:
            out.append(
                f"The held-out runs are fitted worse than the identification runs (mean excess {vv:.2f} "
                f"against {vi:.2f} points): the fit does not carry over to them."
            )
        else:
            out.append(
                f"The held-out runs are fitted about as well as the identification runs (mean excess "
                f"{vv:.2f} against {vi:.2f} points)."
            )
    worst = max(ex, key=lambda e: e.excess_points)
    if above_floor(worst.error_percent, worst.noise_floor_percent) and len(ex) > 1:
        out.append(
            f"The largest excess is in {worst.name} ({worst.role}): {worst.error_percent:.2f}% "
            f"against a floor of {worst.noise_floor_percent:.2f}%."
        )
    gapped = [e for e in ex if e.gaps]
    if gapped:
        said = [f"{e.name} ({len(e.gaps)}, {sum(b - a for a, b in e.gaps):.2f} s)" for e in gapped]
        out.append(
            f"Gaps in the track (count, total length): {_join(said, 'and')}. There are no samples in a gap, "
            "so nothing is compared there; the residual figure marks them."
        )
    return out


def trend_sentences(a: FailureAnalysis) -> list[str]:
    """Significant trends of the excess with a setting, the quiet and untested ones, the heading cosine."""
    out, quiet, fixed = [], [], []
    for key, v in a.trends.variables().items():
        label, unit = VARIABLES[key]
        if not v.varied:
            fixed.append(label)
        elif v.significant:
            how = "grows" if v.slope > 0 else "falls"
            sig = f", {abs(v.t):.1f} SE" if v.t is not None else ""
            out.append(
                f"The error above the noise floor {how} with {label} (slope {v.slope:+.3g} points per "
                f"{unit}{sig}, p = {v.p:.2g}): {HINTS[key]}."
            )
        elif v.se is not None:
            quiet.append(label)
    if quiet:
        out.append(f"No significant trend of the excess with {_join(quiet)} (p >= {TREND_P:g}).")
    if fixed:
        out.append(f"Not varied over the runs, so not tested: {_join(fixed, 'and')}.")
    hc = a.trends.heading_cosine
    if hc.tested and hc.significant:
        out.append(
            f"On the straight runs the mean speed residual follows the cosine of the heading (amplitude "
            f"{hc.amplitude:.3g} m/s, largest at heading {hc.direction:+.2f} rad, p = {hc.p:.2g}): "
            "what a uniform water current of about that speed in that direction would cause."
        )
    return out


def harmonic_sentences(a: FailureAnalysis) -> list[str]:
    """Significant harmonics (odd: an asymmetry) and the phase average."""
    overall = a.harmonics.overall
    out = []
    sig = [o for o in overall if o.significant]
    for o in sig:
        what = (
            "a left-right asymmetry the model does not reproduce"
            if o.k % 2
            else "the simulated speed ripple differs from the measured one in size or phase"
        )
        out.append(
            f"The residual has a significant component at {o.k} f (z = {o.max_z:.1f} at most; significant "
            f"in {o.n_significant} of {o.n} experiments, combined p = {o.p:.2g}): {what}."
        )
    tested = [o for o in overall if o.n > 0]
    if tested and not sig:
        out.append(
            f"The residual has no significant component at harmonics {tested[0].k}-{tested[-1].k} "
            "of the beat frequency."
        )
    if sig and any(o.k % 2 for o in sig):
        out.append(HARMONIC_ODD)
    ph = [p for p in a.phase_average if p.significant]
    n_ph = sum(1 for p in a.phase_average if p.p is not None)
    if ph:
        top = max(ph, key=lambda p: p.ratio)
        out.append(
            f"Averaged over the tail-beat phase, the residual stands out from noise in {len(ph)} of {n_ph} "
            f"experiments (largest in {top.name}: {top.amplitude:.3g} m/s half peak-to-peak, "
            f"{top.ratio:.1f} times its noise level)."
        )
    elif n_ph:
        out.append("Averaged over the tail-beat phase, the residual does not stand out from noise.")
    return out


def whiteness_sentences(a: FailureAnalysis) -> list[str]:
    c = a.whiteness.combined
    if c.n == 0:
        return ["Whiteness was not tested: no experiment is long enough after the start-up."]
    runs = f"{c.n} experiment{'s' if c.n > 1 else ''}"
    test = f"Ljung-Box over {runs}: Q = {c.statistic:.1f} at {c.lags} lags, p = {c.p:.2g}"
    if c.white:
        return [f"Residual is white ({test}): it has no structure in time that this test can see."]
    return [
        f"Residual is not white ({test}; {c.n_not_white} of {c.n} experiments fail alone): the "
        "remaining error has structure in time, which noise would not have."
    ]


def turn_sentences(a: FailureAnalysis) -> list[str]:
    out = []
    for tr in a.turns:
        if tr.skipped is not None:
            out.append(f"Turn {tr.name} not analysed: {tr.skipped}.")
            continue
        rad, rate = tr.radius_error_percent, tr.heading_rate_error_percent
        s = (
            f"Turn {tr.name}: simulated turning radius {tr.radius_sim_m:.3g} m against "
            f"{tr.radius_meas_m:.3g} m measured ({rad:+.1f}%)"
        )
        if rate is not None:
            s += (
                f", mean heading rate {tr.heading_rate_sim:+.3g} against {tr.heading_rate_meas:+.3g} "
                f"rad/s ({rate:+.1f}%)"
            )
        if rad < -TURN_AGREE_PERCENT:
            s += ": the model turns more tightly than the fish."
        elif rad > TURN_AGREE_PERCENT:
            s += ": the model turns less tightly than the fish."
        else:
            s += f": they agree within {TURN_AGREE_PERCENT:g}%."
        if abs(tr.swept_meas_rad) < 0.5:
            s = (
                s[:-1] + f" (the measured track turns only {abs(tr.swept_meas_rad):.2f} rad, so the radius is "
                "poorly determined)."
            )
        out.append(s)
    return out


def bound_sentences(a: FailureAnalysis) -> list[str]:
    if not a.at_bound:
        return []
    names = ", ".join(a.at_bound)
    their = "Its value is" if len(a.at_bound) == 1 else "Their values are"
    return [f"On a bound: {names}. {their} set by the bound, not by the data."]


def failure_sentences(a: FailureAnalysis) -> FailureSentences:
    """Every test's sentences."""
    return FailureSentences(
        error=error_sentences(a),
        trends=trend_sentences(a),
        harmonics=harmonic_sentences(a),
        whiteness=whiteness_sentences(a),
        turns=turn_sentences(a),
        at_bound=bound_sentences(a),
    )


def verdict(a: FailureAnalysis, said: FailureSentences | None = None) -> list[str]:
    """All tests' sentences in page order, and a closing line when no test points at a miss."""
    out = (said or failure_sentences(a)).all()
    if not a.flags:
        out.append(NOTHING_MISSED)
    return out


def _not_distinguishable(row: RankingRow) -> str:
    chance = f"a refit would confirm it with probability {row.detection_probability:.2f}"
    if row.unmimicable_share < 0.5:
        absorbed = ", ".join(row.absorbed_by) or "the baseline parameters"
        why = (
            f"this data cannot tell it from a re-tuning of {absorbed} (only "
            f"{100 * row.unmimicable_share:.1f}% of its signature is its own; {chance})"
        )
    else:
        why = (
            f"its speed signature is too weak for this data's noise ({chance}, although "
            f"{100 * row.unmimicable_share:.0f}% of the signature is its own)"
        )
    design = f"python -m werofi_cg.design DATASET --candidates {','.join(row.typical) or row.effect} --out DIR"
    return (
        f"{row.effect}: at a typical value {why}; it would show in {row.would_show_it}. "
        f"`{design}` suggests the runs that would tell it apart, with their predicted detection (design.json)."
    )


def diagnosis_sentences(record: Diagnosis) -> list[str]:
    """Which effect is missing (or that none is, or that none of the library explains it), and why not others."""
    out = [record.baseline_note[0].upper() + record.baseline_note[1:] + "."] if record.baseline_note else []
    floor, err = record.noise_floor_percent, record.error_percent
    if record.best:
        row = next(r for r in record.ranking if r.effect == record.best)
        pars = ", ".join(
            f"{n} = {v:.4g} [{row.ci95[n][0]:.4g}, {row.ci95[n][1]:.4g}]" for n, v in row.parameters.items()
        )
        out.append(
            f"The missing effect is most likely {record.best}: adding it brings the error from "
            f"{err:.2f}% to {row.error_after_percent:.2f}% (noise floor {floor:.2f}%), "
            f"Delta AIC {row.delta_aic:.1f}; {pars}."
        )
        if not above_floor(err, floor):
            out.append(
                "The error was already near its noise floor: the evidence is the likelihood over all "
                "samples, not the error percentage; much of the effect was absorbed by re-tuned "
                "baseline parameters, which are biased without it (see baseline_after)."
            )
    elif record.unexplained:
        out.append(
            f"No effect of the library explains at least half of the excess error ({err:.2f}% against a "
            f"noise floor of {floor:.2f}%): the model misses something that is not in the library. "
            "The failure analysis above shows where the unexplained residual lives."
        )
    else:
        out.append(
            f"The fit is at its noise floor ({err:.2f}% against {floor:.2f}%): nothing is to be "
            "explained, and no effect is claimed."
        )
    out += [_not_distinguishable(row) for row in record.ranking if not row.distinguishable]
    return out


__all__ = [
    "FailureSentences",
    "diagnosis_sentences",
    "failure_sentences",
    "verdict",
]
