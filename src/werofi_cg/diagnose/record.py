"""The diagnosis record: which effect is missing, as plain typed data (no model, no CasADi).

refits.diagnose makes it; report/ reads it (sentences, the ranking table, diagnosis.json
through report/jsonify.py, whose field order these dataclasses follow).
"""

from __future__ import annotations

from dataclasses import dataclass, field

OPTIONAL = {"json_omit": "none"}  # report/jsonify.py: left out when None


@dataclass(frozen=True)
class RankingRow:
    """One effect of the ranking: its score test and, if it was refitted, what the refit reached.

    Without a refit, ``error_after_percent`` and ``parameters`` are the score test's
    predictions and ``delta_aic`` is None.
    """

    effect: str
    predicted_gain: float
    error_before_percent: float
    error_after_percent: float
    refitted: bool
    parameters: dict[str, float]
    ci95: dict[str, list[float]]
    delta_aic: float | None
    baseline_after: dict[str, float] | None = field(default=None, metadata=OPTIONAL)  # refitted only
    explains_half_the_excess: bool = False
    score_statistic: float = 0.0
    p_value: float = 1.0
    unmimicable_share: float = 0.0
    distinguishable: bool = False
    typical_score: float = 0.0
    typical_delta_aic: float = 0.0
    detection_probability: float = 0.0
    absorbed_by: list[str] = field(default_factory=list)
    absorbed_bias: dict[str, float] = field(default_factory=dict)
    would_show_it: str = ""
    typical: dict[str, float] = field(default_factory=dict)
    refit_error: str | None = field(default=None, metadata=OPTIONAL)  # why the refit failed


@dataclass(frozen=True)
class Diagnosis:
    """The diagnosis record (diagnosis.json without its ``failure`` part)."""

    ranking: list[RankingRow]
    best: str | None  # the confirmed missing effect, if any
    unexplained: bool  # above the floor, and no refit removes half of the excess
    noise_floor_percent: float
    error_percent: float
    excess_percent_points: float
    at_bound: list[str]
    baseline: dict[str, float]
    # Set when the first baseline fit stopped in a local optimum that a refit's baseline escaped (refits.py).
    baseline_note: str | None = field(default=None, metadata=OPTIONAL)


__all__ = ["Diagnosis", "RankingRow"]
