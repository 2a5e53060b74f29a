"""``python -m werofi_cg.fmu --out werofi.fmu``: an FMI 2.0 FMU of the model, for simulation tools.

One self-contained FMU (no Python inside): model exchange (the ODE, with exact directional
derivatives from CasADi) and co-simulation (the model's RK4 at the tunable step_s), or one
of them with --kind. Every model parameter is a tunable parameter with its unit, start,
min and max; the gait is frequency_hz, amplitude_m, bias_rad; the outputs are the marker's
x, y, speed, the heading, the fin angle and both servos' tau, P. --fit starts the
parameters at an identified fish's values. See docs/embed.md.
"""

from __future__ import annotations

import json
from pathlib import Path

from werofi_cg.cli.common import Parser, add_effects_option, select_model
from werofi_cg.errors import UsageError
from werofi_cg.outputs import OutputError, claim_file, publishing

KIND_CHOICES = {"me": ("me",), "cs": ("cs",), "both": ("me", "cs")}


def parser() -> Parser:
    ap = Parser(prog="python -m werofi_cg.fmu", description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", required=True, metavar="FILE.fmu", help="the FMU to write")
    ap.add_argument(
        "--kind",
        default="both",
        choices=sorted(KIND_CHOICES),
        help="model exchange (me), co-simulation (cs) or both in one FMU (default both)",
    )
    ap.add_argument("--fit", metavar="FIT.json", help="start the parameters at this fit's values (identify's fit.json)")
    add_effects_option(ap)
    ap.add_argument("--force", action="store_true", help="replace an existing FILE.fmu that this command wrote")
    return ap


def _check_out(out: str, force: bool) -> Path:
    if not out.endswith(".fmu"):
        raise OutputError(f"--out {out}: expected a file name ending in .fmu")
    return claim_file(out, "fmu", force, "--out")  # ownership, one run per file (werofi_cg.outputs)


def fit_values(path: str, model: object) -> dict[str, float]:
    """The parameters of a fit.json, refused (one line) when it is a fit of another model than ``model``."""
    from werofi_cg.report.fit_report import read_fit

    if not path:
        raise UsageError("--fit '': empty path; name a fit.json")
    values: dict[str, float] = {}
    for section, table in read_fit(Path(path)).items():
        for name, value in table.items():
            if name not in model.param_info:
                raise UsageError(
                    f"--fit {path}: {section}.{name}: the model in use has no such parameter (a fit of another "
                    "model?); if an effect of yours defines it, load it with --effects DIR"
                )
            values[name] = value
    recorded = json.loads(Path(path).read_text(encoding="utf-8")).get("model", {})
    effects = recorded.get("effects_in_model") if isinstance(recorded, dict) else None
    if isinstance(effects, list) and sorted(map(str, effects)) != sorted(model.effects):
        raise UsageError(
            f"--fit {path}: fitted with a model of the effects {', '.join(sorted(map(str, effects)))}; the model in "
            f"use has {', '.join(sorted(model.effects))} (a fit of another model: give the same --effects)"
        )
    return values


def _model(args: object) -> object:
    """The model to package: the library's, or the one --effects derives (the place for another fish's)."""
    select_model(args.effects)
    from werofi_cg.model.compiled import compiled

    return compiled()


def main(argv: list[str] | None = None) -> int:
    args = parser().parse_args(argv)
    out = _check_out(args.out, args.force)
    from werofi_cg.fmu.package import build_fmu, fmi2_headers, platform_folder

    fmi2_headers()  # a missing FMPy is one line, before any model work
    platform_folder()
    model = _model(args)
    values = fit_values(args.fit, model) if args.fit is not None else {}
    with publishing(out) as tmp:
        built = build_fmu(model, tmp, KIND_CHOICES[args.kind], values)
    kinds = " and ".join({"me": "model exchange", "cs": "co-simulation"}[k] for k in built.kinds)
    print(
        f"wrote {out}: FMI 2.0, {kinds}, GUID {built.guid}; co-simulation step_s starts at "
        f"{built.step:.4g} s (1/{1 / built.step:.0f} s, {built.step_source})"
    )
    return 0
