"""What a diagnosis writes: diagnosis.json, diagnosis.html and the failure figures.

The analysis (diagnose/analysis.py), its sentences (report/sentences.py), its figures
(report/figures.py) and the page (report/html.py) are composed here; diagnosis.json is
``document``, converted by report/jsonify.py.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

from werofi_cg.diagnose.analysis import FailureAnalysis, analyse
from werofi_cg.diagnose.record import Diagnosis
from werofi_cg.diagnose.residuals import ExperimentResidual
from werofi_cg.outputs import write_atomic
from werofi_cg.report.jsonify import jsonify
from werofi_cg.report.sentences import FailureSentences, diagnosis_sentences, failure_sentences, verdict

if TYPE_CHECKING:  # only for the signature: writing a diagnosis needs no model
    from werofi_cg.identify.fit import Identification

# The command line prints these (cli/diagnose.py imports the name).


def document(
    record: Diagnosis,
    analysis: FailureAnalysis,
    said: FailureSentences | None = None,
    model: dict[str, object] | None = None,
    servo_power: dict[str, object] | None = None,
) -> dict[str, Any]:
    """diagnosis.json: the record, then under ``failure`` the analysis with its sentences and verdict.

    ``servo_power`` (fit.json's ``servo_loss``, identify/servo_loss.py: measured against simulated
    power, the loss model) follows when the data have P columns; ``model``
    (``cli.common.select_model``: effect folders, files, the C's hash) goes last.
    """
    said = said or failure_sentences(analysis)
    failure = jsonify(analysis) | {"sentences": jsonify(said), "verdict": verdict(analysis, said)}
    doc = jsonify(record) | {"failure": failure}
    doc |= {"servo_power": servo_power} if servo_power is not None else {}
    return doc | ({"model": dict(model)} if model is not None else {})


def write_outputs(
    out: Path,
    record: Diagnosis,
    records: Sequence[ExperimentResidual],
    base: Identification,
    model: dict[str, object] | None = None,
) -> None:
    """Write diagnosis.json, diagnosis.html, the failure and before/after figures into ``out`` (a claim's staging)."""
    from werofi_cg.report.comparison import refit_section
    from werofi_cg.report.figures import plots
    from werofi_cg.report.html import ranking_table, report_sections, report_tables, write_html

    analysis = analyse(records, record.at_bound, record.error_percent, record.noise_floor_percent)
    said = failure_sentences(analysis)
    figures = plots(analysis, records, out)
    refit = refit_section(record, base, out)  # refit_*.png and their section; None without a refit
    missing = "Which effect is missing"
    sections = [*report_sections(analysis, figures, said, refit), (missing, diagnosis_sentences(record), [])]
    tables = report_tables(analysis) | {missing: ranking_table(record)}
    power = base.servo_power_  # None without P columns
    if power is not None:
        from werofi_cg.report.servo_power import plot_power_summary, power_sentences, power_table

        heading = "Servo power: measured against the model"
        plot_power_summary(out / "failure_servo_power.png", power)
        sections.append((heading, power_sentences(power.record), [out / "failure_servo_power.png"]))
        tables[heading] = power_table(power.record)
    write_html(out / "diagnosis.html", "werofi_cg diagnosis", sections, tables)
    doc = document(record, analysis, said, model, None if power is None else power.record)
    write_atomic(out / "diagnosis.json", json.dumps(doc, indent=1) + "\n")


__all__ = ["document", "write_outputs"]
