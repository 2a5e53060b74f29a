"""What a diagnosis writes: diagnosis.json, diagnosis.html and the failure figures, and its sentences."""

from __future__ import annotations

import json
import math
import os
import shutil
import tempfile
from pathlib import Path

import numpy as np

from werofi_cg.diagnose.refits import EXCESS_REL
from werofi_cg.identify.fit import Identification
from werofi_cg.report.fit_report import check_out


def sentences(record: dict) -> list[str]:
    out = []
    floor, err = record["noise_floor_percent"], record["error_percent"]
    if record["best"]:
        row = next(r for r in record["ranking"] if r["effect"] == record["best"])
        pars = ", ".join(
            f"{n} = {v:.4g} [{row['ci95'][n][0]:.4g}, {row['ci95'][n][1]:.4g}]" for n, v in row["parameters"].items()
        )
        out.append(
            f"The missing effect is most likely {record['best']}: adding it brings the error from "
            f"{err:.2f}% to {row['error_after_percent']:.2f}% (noise floor {floor:.2f}%), "
            f"Delta AIC {row['delta_aic']:.1f}; {pars}."
        )
        if record["excess_percent_points"] <= EXCESS_REL * floor:
            out.append(
                "The error was already near its noise floor: the evidence is the likelihood over all "
                "samples, not the error percentage; much of the effect was absorbed by re-tuned "
                "baseline parameters, which are biased without it (see baseline_after)."
            )
    elif record["unexplained"]:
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
    for row in record["ranking"]:
        if not row["distinguishable"]:
            chance = f"a refit would confirm it with probability {row['detection_probability']:.2f}"
            if row["unmimicable_share"] < 0.5:
                absorbed = ", ".join(row["absorbed_by"]) or "the baseline parameters"
                why = (
                    f"this data cannot tell it from a re-tuning of {absorbed} (only "
                    f"{100 * row['unmimicable_share']:.1f}% of its signature is its own; {chance})"
                )
            else:
                why = (
                    f"its speed signature is too weak for this data's noise ({chance}, although "
                    f"{100 * row['unmimicable_share']:.0f}% of the signature is its own)"
                )
            out.append(f"{row['effect']}: at a typical value {why}; it would show in {row['would_show_it']}.")
    return out


def write_outputs(out: Path, record: dict, records: list[dict], base: Identification, force: bool) -> None:
    from werofi_cg.diagnose import failure
    from werofi_cg.report.html import write_html

    out = check_out(out, force, "diagnosis.json")
    out.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(dir=out, prefix=".diagnose-"))
    try:
        analysis = failure.analyse(records, record["at_bound"], record["error_percent"], record["noise_floor_percent"])
        figures = failure.plots(analysis, records, tmp)
        record = dict(record) | {"failure": analysis}
        ranking_rows = [
            [
                r["effect"],
                f"{r['predicted_gain']:+.2f}",
                f"{r['error_before_percent']:.2f}",
                f"{r['error_after_percent']:.2f}" + ("" if r["refitted"] else " (predicted)"),
                "-" if r["delta_aic"] is None else f"{r['delta_aic']:.1f}",
                ("yes" if r["distinguishable"] else "no") + f" ({r['detection_probability']:.2f})",
                ", ".join(r["absorbed_by"]) or "-",
            ]
            for r in record["ranking"]
        ]
        sections = [*failure.report_sections(analysis, figures), ("Which effect is missing", sentences(record), [])]
        tables = failure.report_tables(analysis) | {
            "Which effect is missing": [
                [
                    "effect",
                    "predicted gain [pts]",
                    "error before [%]",
                    "error after [%]",
                    "Delta AIC",
                    "distinguishable (P detect)",
                    "absorbed by",
                ],
                *ranking_rows,
            ]
        }
        write_html(tmp / "diagnosis.html", "werofi_cg diagnosis", sections, tables)
        (tmp / "diagnosis.json").write_text(json.dumps(_jsonable(record), indent=1) + "\n")
        names = [f.name for f in figures] + ["diagnosis.html", "diagnosis.json"]
        for name in names:
            os.replace(tmp / name, out / name)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def _jsonable(obj: object) -> object:
    if isinstance(obj, dict):
        return {str(k): _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return _jsonable(obj.tolist())
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    return obj
