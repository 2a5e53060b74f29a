"""Two coverage studies (bench.coverage --json) compared on the sets both ran.

Why: a change to the fit (its starts, its intervals) is judged on the same truths and the
same noise, not on two samples of sets. A study cut short is compared on its sets only,
and the sets where one study misses many parameters at once, a sign that its fit stopped
in another valley, are listed for each.

    python -m bench.coverage_pair OLD.json NEW.json [--many 5] [--evaluate]
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
from pathlib import Path

from bench.coverage import SAME_OR_DEFAULT, covers

# What makes a set: its truths, runs and noise (bench.coverage.draw_set, one_set).
SET_DEFINING = ("seed", "free", "design", "duration", "rate", "step")
OBJECTIVE_TIE = 1e-5  # relative: two fits of one set in the same valley agree closer than this


def _sets(path: str, ap: argparse.ArgumentParser) -> tuple[dict[int, dict], list[int], dict]:
    """A study's fitted sets by index, the indices of its failed fits, its settings."""
    try:
        data = json.loads(Path(path).read_text())
        sets, settings = data["sets"], data["settings"]
        return {r["index"]: r for r in sets if "error" not in r}, [r["index"] for r in sets if "error" in r], settings
    except (OSError, ValueError, KeyError, TypeError) as exc:
        ap.error(f"{path}: not a bench.coverage --json file ({exc})")


def compare(old: dict[int, dict], new: dict[int, dict], many: int, failed: tuple[list[int], list[int]]) -> str:
    """The markdown table of both studies' coverage on their common sets, and each one's sets that miss ``many``."""
    lines = [
        f"{label}: {len(f)} failed fits{': ' + ', '.join(map(str, f)) if f else ''}"
        for label, f in zip(("first", "second"), failed)
    ]
    common = sorted(old.keys() & new.keys())
    if not common:
        return "\n".join([*lines, "no set in common"]) + "\n"
    names = list(old[common[0]]["intervals"])
    lines += [
        f"{len(common)} sets in common (indices {common[0]}-{common[-1]}), both fitted",
        "",
        "| study | " + " | ".join(names) + " |",
        "|---|" + "---|" * len(names),
    ]
    for label, study in (("first", old), ("second", new)):
        cov = [sum(covers(study[i], n) for i in common) / len(common) for n in names]
        lines.append(f"| {label} | " + " | ".join(f"{c:.3f}" for c in cov) + " |")
    lines.append("")
    for label, study in (("first", old), ("second", new)):
        bad = [i for i in common if sum(not covers(study[i], n) for n in names) >= many]
        lines.append(f"{label}: {len(bad)} sets miss {many} or more: {', '.join(map(str, bad)) or '-'}")
    both = [i for i in common if "objective" in old[i] and "objective" in new[i]]  # recorded since the screen
    if both:
        ratio = {i: new[i]["objective"] / old[i]["objective"] - 1 for i in both}
        deeper = [f"{i} ({ratio[i]:+.2%})" for i in both if ratio[i] < -OBJECTIVE_TIE]
        shallower = [f"{i} ({ratio[i]:+.2%})" for i in both if ratio[i] > OBJECTIVE_TIE]
        lines.append(f"objective, second against first, over {len(both)} sets:")
        lines.append(f"  lower in {len(deeper)}: {', '.join(deeper) or '-'}")
        lines.append(f"  higher in {len(shallower)}: {', '.join(shallower) or '-'}")
    return "\n".join(lines) + "\n"


def evaluate_objectives(study: dict[int, dict], settings: dict) -> None:
    """Each set's objective at its estimate, for a study from before ``objective`` was recorded.

    The set's data are made again (bench.coverage.draw_set, same noise seed) and the model is
    evaluated once at the recorded estimate, with the study's step, objective and noise model.
    """
    from bench.coverage import make_set, set_fit

    free = tuple(settings["free"].split(","))
    design = settings.get("design", SAME_OR_DEFAULT["design"])
    for index, record in study.items():
        if "objective" in record:
            continue
        with tempfile.TemporaryDirectory(prefix="coverage-pair-") as tmp:
            truth, data = make_set(
                Path(tmp),
                index,
                settings["seed"],
                free,
                design,
                settings["duration"],
                settings["rate"],
                settings["step"],
            )
            fit = set_fit(truth, free, settings["step"], settings["objective"], settings["noise_bias"])
            record["objective"] = fit.evaluate(data, record["estimate"]).objective_value_


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m bench.coverage_pair", description=__doc__.split("\n\n")[0])
    ap.add_argument("first", help="a bench.coverage --json file")
    ap.add_argument("second", help="another, with the same --seed, --free and --design")
    ap.add_argument("--many", type=int, default=5, help="list the sets that miss this many parameters (default 5)")
    ap.add_argument(
        "--evaluate",
        action="store_true",
        help="recompute the objective at each estimate where a study lacks it (one simulation per set)",
    )
    a = ap.parse_args(argv)
    (old, f_old, s_old), (new, f_new, s_new) = _sets(a.first, ap), _sets(a.second, ap)
    differ = [
        f"{k} {s_new.get(k, SAME_OR_DEFAULT.get(k))} against {s_old.get(k, SAME_OR_DEFAULT.get(k))}"
        for k in SET_DEFINING
        if s_old.get(k, SAME_OR_DEFAULT.get(k)) != s_new.get(k, SAME_OR_DEFAULT.get(k))
    ]
    if differ:
        ap.error(f"{a.second}: not the sets of {a.first} ({'; '.join(differ)})")
    if a.evaluate:
        common = old.keys() & new.keys()
        evaluate_objectives({i: old[i] for i in common}, s_old)
        evaluate_objectives({i: new[i] for i in common}, s_new)
    sys.stdout.write(compare(old, new, a.many, (f_old, f_new)))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
