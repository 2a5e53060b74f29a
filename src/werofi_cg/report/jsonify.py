"""The one converter from results to JSON-ready Python: dataclasses, numpy, non-finite floats.

``jsonify(obj)`` returns plain dicts, lists, str, int, float, bool and None, ready for
``json.dumps(..., allow_nan=False)``:

- a dataclass becomes a dict of its fields in declaration order (``dataclasses.fields``);
- a dict keeps its order, keys as str; a list, tuple or numpy array becomes a list;
- numpy scalars become Python ones; bool stays bool (not int); NaN and infinity become
  None (strict JSON has neither).

Field metadata (plain strings, so the result modules need not import this one):

- ``{"json_key": "F"}``: the JSON key, where it differs from the field name;
- ``{"json_omit": "none"}``: the key is left out when the value is None (an optional
  part, such as ``skipped``: a reader tells the variants apart by which keys exist);
- ``{"json_omit": "<other field>"}``: left out when that other field is None (a group of
  values that exists only together, e.g. a test's statistics when it was not skipped).
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np

KEY = "json_key"
OMIT = "json_omit"


def _omitted(obj: Any, f: dataclasses.Field) -> bool:
    rule = f.metadata.get(OMIT)
    if rule is None:
        return False
    return getattr(obj, f.name if rule == "none" else rule) is None


def jsonify(obj: Any) -> Any:
    """``obj`` as JSON-ready Python (module docstring); other objects are returned as they are."""
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        return {
            f.metadata.get(KEY, f.name): jsonify(getattr(obj, f.name))
            for f in dataclasses.fields(obj)
            if not _omitted(obj, f)
        }
    if isinstance(obj, dict):
        return {str(k): jsonify(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple | np.ndarray):
        return [jsonify(v) for v in obj]
    if isinstance(obj, bool | np.bool_):  # before int: bool is an int
        return bool(obj)
    if isinstance(obj, int | np.integer):
        return int(obj)
    if isinstance(obj, float | np.floating):
        return float(obj) if math.isfinite(obj) else None
    return obj


__all__ = ["KEY", "OMIT", "jsonify"]
