"""The FMU's modelDescription.xml (FMI 2.0), written from the variable table, and its GUID.

The GUID is a hash of the description itself (written with a placeholder in its place):
two FMUs share it only when their descriptions are the same, and the FMU's C refuses an
instantiation with any other (fmi2Instantiate checks it).
"""

from __future__ import annotations

import hashlib
from collections.abc import Sequence
from xml.sax.saxutils import quoteattr

from werofi_cg.fmu.variables import Variable, state_dependencies
from werofi_cg.model.compiled import CompiledModel

KINDS = ("me", "cs")
GUID_PLACEHOLDER = "{00000000-0000-0000-0000-000000000000}"
#: SI base-unit exponents of the units the model uses (FMI 2.0 BaseUnit attributes).
BASE_UNITS: dict[str, dict[str, int]] = {
    "m": {"m": 1},
    "s": {"s": 1},
    "rad": {"rad": 1},
    "Hz": {"s": -1},
    "1/s": {"s": -1},
    "m/s": {"m": 1, "s": -1},
    "m/s2": {"m": 1, "s": -2},
    "rad/s": {"rad": 1, "s": -1},
    "rad/s2": {"rad": 1, "s": -2},
    "N m": {"kg": 1, "m": 2, "s": -2},
    "W": {"kg": 1, "m": 2, "s": -3},
    "N m/rad": {"kg": 1, "m": 2, "s": -2, "rad": -1},
    "N m s/rad": {"kg": 1, "m": 2, "s": -1, "rad": -1},
    "N m s^2": {"kg": 1, "m": 2},
    "N m^2": {"kg": 1, "m": 3, "s": -2},
}


def _num(v: float) -> str:
    return repr(float(v))


def _variable(v: Variable, vr: int) -> str:
    attrs = [f"name={quoteattr(v.name)}", f'valueReference="{vr}"', f"description={quoteattr(v.description)}"]
    attrs += [f'causality="{v.causality}"', f'variability="{v.variability}"']
    if v.initial:
        attrs.append(f'initial="{v.initial}"')
    real = []
    if v.unit:
        real.append(f"unit={quoteattr(v.unit)}")
    if v.derivative is not None:
        real.append(f'derivative="{v.derivative}"')
    for key, value in (("start", v.start), ("min", v.minimum), ("max", v.maximum)):
        if value is not None:
            real.append(f'{key}="{_num(value)}"')
    return f"    <ScalarVariable {' '.join(attrs)}>\n      <Real {' '.join(real)}/>\n    </ScalarVariable>"


def _units(variables: Sequence[Variable]) -> str:
    lines = ["  <UnitDefinitions>"]
    for unit in sorted({v.unit for v in variables if v.unit}):
        base = BASE_UNITS.get(unit)
        if base is None:
            lines.append(f"    <Unit name={quoteattr(unit)}/>")
        else:
            exps = " ".join(f'{k}="{e}"' for k, e in base.items())
            lines.append(f"    <Unit name={quoteattr(unit)}>\n      <BaseUnit {exps}/>\n    </Unit>")
    return "\n".join([*lines, "  </UnitDefinitions>"])


def _structure(model: CompiledModel, variables: Sequence[Variable]) -> str:
    index = {id(v): k + 1 for k, v in enumerate(variables)}  # FMI's 1-based ModelVariables index
    state_index = [index[id(v)] for v in variables if v.role == "state"]

    def unknown(v: Variable, with_deps: bool = True) -> str:
        if not with_deps:
            return f'      <Unknown index="{index[id(v)]}"/>'
        deps = " ".join(str(state_index[i]) for i in state_dependencies(model, v))
        return f'      <Unknown index="{index[id(v)]}" dependencies="{deps}"/>'

    outputs = [unknown(v) for v in variables if v.role == "output"]
    derivs = [unknown(v) for v in variables if v.role == "derivative"]
    # At initialization everything calculated depends on the parameters: no dependencies attribute (all knowns).
    initial = [unknown(v, False) for v in variables if v.role in ("output", "state", "derivative", "calc")]
    initial.sort(key=lambda line: int(line.split('"')[1]))
    return "\n".join(
        [
            "  <ModelStructure>",
            "    <Outputs>",
            *outputs,
            "    </Outputs>",
            "    <Derivatives>",
            *derivs,
            "    </Derivatives>",
            "    <InitialUnknowns>",
            *initial,
            "    </InitialUnknowns>",
            "  </ModelStructure>",
        ]
    )


def model_description(
    model: CompiledModel,
    variables: Sequence[Variable],
    identifier: str,
    sources: Sequence[str],
    kinds: Sequence[str],
    description: str,
    tool: str,
    stop_time: float,
) -> tuple[str, str]:
    """(modelDescription.xml, GUID) for ``variables`` (value reference = position in the list)."""
    files = "\n".join(f"      <File name={quoteattr(s)}/>" for s in sources)
    common = 'providesDirectionalDerivative="true" canGetAndSetFMUstate="false" canSerializeFMUstate="false"'
    kind_xml = []
    if "me" in kinds:
        kind_xml.append(
            f'  <ModelExchange modelIdentifier="{identifier}" {common} completedIntegratorStepNotNeeded="true">\n'
            f"    <SourceFiles>\n{files}\n    </SourceFiles>\n  </ModelExchange>"
        )
    if "cs" in kinds:
        kind_xml.append(
            f'  <CoSimulation modelIdentifier="{identifier}" {common} canHandleVariableCommunicationStepSize="true">\n'
            f"    <SourceFiles>\n{files}\n    </SourceFiles>\n  </CoSimulation>"
        )
    text = "\n".join(
        [
            '<?xml version="1.0" encoding="UTF-8"?>',
            f'<fmiModelDescription fmiVersion="2.0" modelName={quoteattr(str(model.manifest["model"]))}',
            f'  guid="{GUID_PLACEHOLDER}" description={quoteattr(description)}',
            f'  generationTool={quoteattr(tool)} variableNamingConvention="structured" numberOfEventIndicators="0">',
            *kind_xml,
            _units(variables),
            f'  <DefaultExperiment startTime="0.0" stopTime="{_num(stop_time)}" tolerance="1e-06" stepSize="0.02"/>',
            "  <ModelVariables>",
            *(_variable(v, vr) for vr, v in enumerate(variables)),
            "  </ModelVariables>",
            _structure(model, variables),
            "</fmiModelDescription>",
            "",
        ]
    )
    digest = hashlib.sha256(text.encode()).hexdigest()
    guid = f"{{{digest[:8]}-{digest[8:12]}-{digest[12:16]}-{digest[16:20]}-{digest[20:32]}}}"
    return text.replace(GUID_PLACEHOLDER, guid), guid


__all__ = ["KINDS", "model_description"]
