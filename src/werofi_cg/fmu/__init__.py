"""FMI 2.0 FMUs of a generated model, for simulation tools (OpenModelica, Simulink, Dymola, FMPy, co-simulation).

``python -m werofi_cg.fmu --out werofi.fmu`` (werofi_cg.cli.fmu) builds one FMU with model
exchange and co-simulation, no Python inside: the generated C, its C API and the FMU's own
fmi2 entry points (csource.py), compiled for this platform, and a modelDescription.xml
(description.py) written from one variable table (variables.py). package.py puts it
together. docs/embed.md shows it in use.
"""

from werofi_cg.fmu.package import Built, build_fmu

__all__ = ["Built", "build_fmu"]
