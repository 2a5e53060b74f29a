"""Before and after: what freeing an effect changes, as figures and sentences.

A ``Comparison`` (report/compared.py) holds a fit before (the baseline, or any fit) and
one or more fits after (a diagnosis's refits: ``refit_comparison``; or a second fit of
the same data set: report/compare_fits.py for ``identify --compare``), all fitted or
evaluated on one data set. ``comparison_plots`` writes four PNGs (comparison_figures.py):

- ``<prefix>_errors.png``: each run's error under every model, beside its noise floor;
- ``<prefix>_speed.png``: the worst run's measured speed against the simulated speed
  before and under the best fit after, the residual over time, the last beats enlarged;
- ``<prefix>_phase.png``: the residual over the tail-beat phase before and after;
- ``<prefix>_parameters.png``: every parameter under every model with its 95% interval.

A diagnosis writes them as ``refit_*.png`` and shows them on diagnosis.html
(``refit_section``); ``identify --compare`` writes ``compare_*.png``.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from werofi_cg.diagnose.floor import above_floor
from werofi_cg.diagnose.record import Diagnosis, RankingRow
from werofi_cg.report.compared import Compared, Comparison, Run, interval, moved, parameter_names, runs_of
from werofi_cg.report.comparison_figures import PLOTS

if TYPE_CHECKING:
    from werofi_cg.identify.fit import Identification

KINDS = ("errors", "speed", "phase", "parameters")
HEADING = "Before and after the refit"


def comparison_plots(c: Comparison, outdir: Path, prefix: str) -> list[Path]:
    """Write ``<prefix>_errors``, ``_speed``, ``_phase`` and ``_parameters`` (.png) into ``outdir``."""
    outdir = Path(outdir)
    outdir.mkdir(parents=True, exist_ok=True)
    return [PLOTS[kind](c, outdir / f"{prefix}_{kind}.png") for kind in KINDS]


def comparison_sentences(c: Comparison) -> list[str]:
    """What the four figures show, in words, in their order."""
    b, a = c.before, c.best
    aic = "" if a.delta_aic is None else f"; Delta AIC {a.delta_aic:.0f}"
    runs, w = list(b.runs), c.worst_run
    fell = sum(a.runs[n].error_percent < b.runs[n].error_percent for n in runs)
    at = [sum(not above_floor(m.runs[n].error_percent, m.runs[n].floor_percent) for n in runs) for m in (b, a)]
    out = [
        f"{c.headline()}{aic}.",
        f"The error falls in {fell} of {len(runs)} runs, held-out runs included; at their noise floor: "
        f"{at[0]} runs before, {at[1]} with {c.change}.",
        f"Worst run under the {b.label}: {w}, {b.runs[w].error_percent:.1f}% against a floor of "
        f"{b.runs[w].floor_percent:.1f}%; {a.runs[w].error_percent:.1f}% with {c.change}.",
    ]
    tested = [pair for pair in c.phases.values() if pair[0].ratio is not None and pair[1].ratio is not None]
    if tested:
        med = [float(np.median([pair[k].ratio for pair in tested])) for k in (0, 1)]
        sig = [sum(pair[k].significant for pair in tested) for k in (0, 1)]
        out.append(
            f"Over the tail-beat phase the residual's structure falls from a median {med[0]:.1f} to {med[1]:.1f} "
            f"times the noise level (significant in {sig[0]} of {len(tested)} runs before, {sig[1]} after)."
        )
    shifted = [n for n in b.fit.names_ if moved(c, n)]
    if shifted:
        moves = ", ".join(f"{n} {b.fit.params_[n]:.3g} → {a.fit.params_[n]:.3g}" for n in shifted)
        out.append(f"Parameters whose value lies outside the other model's 95% interval: {moves}.")
    else:
        out.append("No parameter's value lies outside the other model's 95% interval.")
    if c.absorbed_by:
        out.append(f"The ranking named {', '.join(c.absorbed_by)} as absorbing the effect without it.")
    return out


# ----------------------------------------------------------------------------------------- a diagnosis
def _evaluate_refit(base: Identification, row: RankingRow) -> Identification:
    """The refit of ``row`` rebuilt at its parameters on the baseline's experiments (no solve)."""
    from werofi_cg.measurements.dataset import Dataset

    experiments = tuple(s.experiment for s in [*base.setups_, *base.validate_setups_])
    fit = base.variant(list(row.parameters), verbose=False)
    return fit.evaluate(
        Dataset("refit", Path("."), experiments), (row.baseline_after or {}) | row.parameters, base.model_
    )


def refit_comparison(
    record: Diagnosis, base: Identification, refits: Mapping[str, Identification] | None = None
) -> Comparison | None:
    """The baseline against every refitted effect, the best (or lowest Delta AIC) first; None without a refit.

    ``refits`` are the refitted fits by effect (diagnose/refits.py's ``Refit.fit``); an effect
    missing there is rebuilt from its ranking row at the refit's parameters.
    """
    rows = [r for r in record.ranking if r.refitted and r.delta_aic is not None]
    if not rows:
        return None
    rows.sort(key=lambda r: (r.effect != record.best, r.delta_aic))
    refits = refits or {}
    after = [Compared(f"+ {r.effect}", refits.get(r.effect) or _evaluate_refit(base, r), r.delta_aic) for r in rows]
    best = rows[0]
    return Comparison(
        (Compared("baseline", base), *after),
        f"{best.effect} ({', '.join(best.parameters)})",
        confirmed=record.best is not None,
        absorbed_by=tuple(best.absorbed_by),
        param_info=base.model_.param_info,
    )


def refit_section(
    record: Diagnosis, base: Identification, outdir: Path, refits: Mapping[str, Identification] | None = None
) -> tuple[str, list[str], list[Path]] | None:
    """Write ``refit_*.png`` into ``outdir``; the page's section (heading, sentences, figures), None without a refit."""
    c = refit_comparison(record, base, refits)
    if c is None:
        return None
    figures = comparison_plots(c, outdir, "refit")
    return HEADING, comparison_sentences(c), figures


__all__ = [
    "HEADING",
    "KINDS",
    "Compared",
    "Comparison",
    "Run",
    "comparison_plots",
    "comparison_sentences",
    "interval",
    "moved",
    "parameter_names",
    "refit_comparison",
    "refit_section",
    "runs_of",
]
