"""Plausibility checks of a data set's experiments: MODEL.md Sec. 9 ranges, clocks, shared files."""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from werofi_cg.measurements.errors import DataError
from werofi_cg.measurements.manifest import CPG_KEYS, failer
from werofi_cg.measurements.tracks import MAX_TIME_S
from werofi_cg.model import ranges

#: A track starting this long after (or before) the CPG start is suspicious: the model
#: swims that unrecorded time from rest, longer than the shortest operating run.
MAX_START_OFFSET_S = 10.0
#: A hobby servo draws tens of watts at the most; a median |P| above this is in milliwatts.
MAX_MEDIAN_POWER_W = 1000.0


def check_settings(merged: dict[str, Any], where: dict[str, str], manifest: str) -> list[str]:
    """MODEL.md Sec. 9 on the experiment's settings: refuse outside accepted, warn outside operating."""

    def fail(key: str) -> ranges.Fail:
        return failer(manifest, where[key], key)

    found: list[str | None] = []

    def note(key: str, warning: str | None) -> None:
        found.append(None if warning is None else f"{manifest} {where[key]} key {key!r}: {warning}")

    note("frequency_hz", ranges.check("frequency", merged["frequency_hz"], "frequency_hz", fail("frequency_hz")))
    if "amplitude_m" in merged:
        note("amplitude_m", ranges.check("amplitude", merged["amplitude_m"], "amplitude_m", fail("amplitude_m")))
    if "gamma" in merged:
        for i, g in enumerate(merged["gamma"]):
            note("gamma", ranges.check_cpg(f"gamma{i + 1}", g, f"gamma[{i}]", fail("gamma")))
    if "bias_rad" in merged:
        note("bias_rad", ranges.check("bias", merged["bias_rad"], "bias_rad", fail("bias_rad")))
    if "marker" in merged:
        note("marker", ranges.check_marker(merged["marker"], "marker", fail("marker")))
    for key in CPG_KEYS:
        if key in merged:
            note(key, ranges.check_cpg(key, merged[key], key, fail(key)))
    if "heading0_rad" in merged:
        note("heading0_rad", ranges.check("heading", merged["heading0_rad"], "heading0_rad", fail("heading0_rad")))
    found += _overridden(merged, where, manifest)
    if "t0_s" in merged and abs(merged["t0_s"]) > MAX_TIME_S:
        raise fail("t0_s")(
            f"{merged['t0_s']:g} s; expected the CPG start in the track's clock, |t0_s| <= {MAX_TIME_S:g} s"
        )
    return [w for w in found if w is not None]


def _overridden(merged: dict[str, Any], where: dict[str, str], manifest: str) -> list[str]:
    """Warnings where a Table I parameter contradicts the key that would have set it (frequency_hz, bias_rad).

    The parameter wins (DATA.md: any CPG parameter by name overrides), but a run whose
    frequency_hz says 2 Hz while nu1 = nu2 = 4 swims at 4 Hz: one of them is a slip.
    """
    said = []
    for keys, key, value, unit in (
        (("nu1", "nu2"), "frequency_hz", merged["frequency_hz"], "Hz"),
        (("b1", "b2"), "bias_rad", merged.get("bias_rad", 0.0), "rad"),
    ):
        other = [k for k in keys if k in merged and not math.isclose(merged[k], value, rel_tol=1e-9, abs_tol=1e-12)]
        if other:
            given = " and ".join(f"{k} = {merged[k]:g}" for k in other)
            said.append(
                f"{manifest} {where[other[0]]} key {other[0]!r}: {given} {unit} override {key} = {value:g} {unit}; "
                f"the run is simulated with {given}: is one of them a slip?"
            )
    return said


def check_times(t: np.ndarray, t0: float, shown: str, span: str, manifest: str, where: dict[str, str]) -> list[str]:
    """The record's start and end against the CPG start t0_s (MODEL.md Sec. 9)."""

    def track_fail(expected: str) -> DataError:
        return DataError(shown, span, expected)

    warnings: list[str] = []
    key_where = f"{where.get('t0_s', '[defaults]')} key 't0_s'"
    if t[-1] <= t0:
        raise DataError(
            manifest,
            key_where,
            f"t0_s = {t0:g} s is not before the last sample of {shown} ({t[-1]:g} s); "
            "expected the CPG to start during the record",
        )
    ranges.check(
        "duration", float(t[-1] - t0), f"the simulated time from t0_s = {t0:g} s to the last sample", track_fail
    )
    offset = float(t[0] - t0)
    if offset < 0 and abs(offset) <= MAX_START_OFFSET_S and "t0_s" not in where:
        warnings.append(
            f"{shown}: column 't' starts at {t[0]:g} s, before the CPG starts (t = 0: times are seconds since the "
            "CPG started; no t0_s says otherwise); the model holds the fish at rest until then"
        )
    if abs(offset) > MAX_START_OFFSET_S:
        side = "after" if offset > 0 else "before"
        warnings.append(
            f"{shown}: column 't' starts at {t[0]:g} s, {abs(offset):g} s {side} the CPG starts (t0_s = {t0:g}); "
            "the model is simulated from the CPG start, so check the clock"
        )
    return warnings


def shared_file_warnings(experiments: Sequence[Any], manifest: str) -> list[str]:
    """The same CSV under two experiments (``dataset.Experiment``) at different frequencies cannot be both swims."""
    by_file: dict[Path, list[Any]] = {}
    for e in experiments:
        by_file.setdefault(e.file.resolve(), []).append(e)
    warnings = []
    for group in by_file.values():
        freqs = {e.frequency_hz for e in group}
        if len(freqs) > 1:
            names = ", ".join(f"{e.name} ({e.frequency_hz:g} Hz)" for e in group)
            warnings.append(
                f"{manifest}: experiments {names} read the same file {group[0].file.name}; a copy-paste slip?"
            )
        elif len(group) > 1:
            names = ", ".join(e.name for e in group)
            warnings.append(
                f"{manifest}: experiments {names} read the same file {group[0].file.name} at the same frequency: "
                "one swim counted twice (it weighs double in the fit); a copy-paste slip?"
            )
    return warnings


def check_power(columns: dict[str, np.ndarray], shown: str, span: str) -> None:
    """The servo power columns (DATA.md): both or neither, in watts. Negative values are data (back-driven).

    NaN and empty fields are refused by the CSV reader already (tracks.py: finite numbers only).
    """
    present = [c for c in ("P1", "P2") if c in columns]
    if len(present) == 1:
        other = "P2" if present[0] == "P1" else "P1"
        raise DataError(
            shown, "header", f"column {present[0]!r} without {other!r}; expected both servo powers P1, P2 or neither"
        )
    for name in present:
        median = float(np.median(np.abs(columns[name])))
        if median > MAX_MEDIAN_POWER_W:
            raise DataError(
                shown, span, f"column {name!r} has median |P| = {median:g}, which looks like milliwatts; expected W"
            )
