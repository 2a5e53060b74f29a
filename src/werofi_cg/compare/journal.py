"""Finished gaits kept in the cache, so that ``--resume`` continues an interrupted comparison.

Each gait's result is written, as it arrives, to ``cache_root()/compare/<key>.json``, the
key hashing the job (design folder, gait, matched amplitude, loss parameters, step) and the
hash of the design's C, so a result is found again only for exactly the same computation.
Nothing goes into the output folder until the comparison is complete (outputs' claim). A
run with ``--resume`` takes the results found and computes the rest; one without computes
everything again (and replaces what it finds). Floats go through JSON as ``repr``, which
reads back to the same bits.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import asdict
from pathlib import Path

from werofi_cg.compare.gaits import GaitJob, GaitResult
from werofi_cg.model.build import cache_root, manifest
from werofi_cg.outputs import write_atomic

FORMAT = 2


def job_key(job: GaitJob) -> str:
    """The hash of everything ``job``'s result depends on."""
    record = {"format": FORMAT, "job": asdict(job), "c_sha256": manifest(Path(job.generated)).get("c_sha256")}
    return hashlib.sha256(json.dumps(record, sort_keys=True).encode()).hexdigest()[:24]


def _path(job: GaitJob) -> Path:
    return cache_root() / "compare" / f"{job_key(job)}.json"


def _tuples(value: object) -> object:
    if isinstance(value, list):
        return tuple(_tuples(v) for v in value)
    return value


def load(job: GaitJob) -> GaitResult | None:
    """The journalled result of ``job``, or None (none, or one that does not read back as this job's)."""
    path = _path(job)
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
        fields = {k: _tuples(v) for k, v in data.items() if k != "job"}
        result = GaitResult(job=job, **fields)
    except (OSError, ValueError, TypeError):
        return None
    return result if GaitJob(**{k: _tuples(v) for k, v in data["job"].items()}) == job else None


def save(result: GaitResult) -> None:
    """Journal ``result`` (atomically: a crash leaves the old file or the new one)."""
    path = _path(result.job)
    path.parent.mkdir(parents=True, exist_ok=True)
    write_atomic(path, json.dumps(asdict(result)) + "\n")


__all__ = ["job_key", "load", "save"]
