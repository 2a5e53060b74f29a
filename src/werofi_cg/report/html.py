"""One self-contained HTML page: headings, sentences, tables and figures, nothing fetched from elsewhere.

The page is meant to be mailed, archived or opened offline years later, so every image is
embedded as a base64 data URI, the style sheet is inline, and the page links to nothing
outside itself (only to its own sections). It is written to a temporary file beside the
target and moved into place, so a reader never sees half a page.

``report_tables``, ``report_sections`` and ``ranking_table`` lay a diagnosis out on it: the
tables and sections of a failure analysis (diagnose/analysis.py, its sentences from
report/sentences.py) and the ranking of the missing effect (diagnose/refits.py).
"""

from __future__ import annotations

import base64
import html
import os
import tempfile
from pathlib import Path

from werofi_cg.diagnose.analysis import HARMONIC_NOTE, HARMONIC_ODD, VARIABLES, FailureAnalysis
from werofi_cg.diagnose.record import Diagnosis
from werofi_cg.diagnose.statistics import TREND_P
from werofi_cg.diagnose.tailbeat import HARMONIC_P
from werofi_cg.report.sentences import FailureSentences, failure_sentences, verdict

# The image types a browser shows from a data URI; the suffix decides, as for a file on disk.
MIME = {".png": "image/png", ".jpg": "image/jpeg", ".jpeg": "image/jpeg", ".gif": "image/gif", ".svg": "image/svg+xml"}

CSS = """
body { font-family: system-ui, -apple-system, "Segoe UI", Helvetica, Arial, sans-serif; margin: 2em auto;
       max-width: 72em; padding: 0 1.5em; color: #1d1d1f; line-height: 1.45; }
h1 { font-size: 1.6em; border-bottom: 2px solid #444; padding-bottom: 0.2em; }
h2 { font-size: 1.25em; margin-top: 2em; border-bottom: 1px solid #bbb; padding-bottom: 0.15em; }
nav ol { columns: 2; font-size: 0.95em; }
p { margin: 0.45em 0; }
figure { margin: 1em 0; }
figure img { max-width: 100%; height: auto; border: 1px solid #ddd; }
figcaption { font-size: 0.85em; color: #555; }
table { border-collapse: collapse; margin: 0.8em 0; font-size: 0.9em; }
th, td { border: 1px solid #ccc; padding: 0.25em 0.6em; text-align: right; }
th { background: #f0f0f0; }
td:first-child, th:first-child { text-align: left; }
caption { text-align: left; font-weight: 600; padding-bottom: 0.3em; }
"""

Section = tuple[str, list[str], list[Path]]
Table = list[list[str]]
WHITENESS_TEXT = (
    "Ljung-Box test of: the residual after start-up, sampled about one speed-estimator window apart "
    "(0.3 s, so that the estimator's own smoothing of the noise does not correlate neighbours), is "
    "uncorrelated at lags 1..h. White (p > 0.05): no structure in time that the test can see; a "
    "constant offset is not detected by it."
)


def _image(path: Path) -> str:
    """An <img> with the file's bytes as a data URI."""
    path = Path(path)
    mime = MIME.get(path.suffix.lower())
    if mime is None:
        raise ValueError(
            f"write_html: figure {path}: unsupported type {path.suffix!r}; expected one of {', '.join(sorted(MIME))}"
        )
    if not path.is_file():
        raise FileNotFoundError(f"write_html: figure {path} does not exist")
    data = base64.b64encode(path.read_bytes()).decode("ascii")
    alt = html.escape(path.stem.replace("_", " "))
    return f'<figure><img src="data:{mime};base64,{data}" alt="{alt}"><figcaption>{alt}</figcaption></figure>'


def _table(name: str, rows: list[list[str]]) -> str:
    """An HTML table; the first row is the header."""
    if not rows:
        return ""
    head = "".join(f"<th>{html.escape(str(c))}</th>" for c in rows[0])
    body = "".join("<tr>" + "".join(f"<td>{html.escape(str(c))}</td>" for c in row) + "</tr>" for row in rows[1:])
    return f"<table><caption>{html.escape(name)}</caption><thead><tr>{head}</tr></thead><tbody>{body}</tbody></table>"


def render_html(title: str, sections: list[Section], tables: dict[str, list[list[str]]] | None = None) -> str:
    """The page as a string (see ``write_html``)."""
    tables = dict(tables or {})
    parts: list[str] = []
    toc: list[str] = []
    for k, section in enumerate(sections):
        if len(section) != 3:
            raise ValueError(f"write_html: section {k} must be (heading, sentences, figures), got {len(section)} items")
        heading, sentences, figures = section
        if isinstance(sentences, str) or isinstance(figures, str | Path):
            raise ValueError(f"write_html: section {heading!r}: sentences and figures must be lists")
        anchor = f"sec-{k + 1}"
        toc.append(f'<li><a href="#{anchor}">{html.escape(heading)}</a></li>')
        body = [f'<section id="{anchor}"><h2>{html.escape(heading)}</h2>']
        body += [f"<p>{html.escape(s)}</p>" for s in sentences]
        # A table named like a section belongs to it: shown after the text, before the figures.
        if heading in tables:
            body.append(_table(heading, tables.pop(heading)))
        body += [_image(p) for p in figures]
        body.append("</section>")
        parts.append("\n".join(body))
    for k, (name, rows) in enumerate(tables.items(), start=len(sections) + 1):
        anchor = f"sec-{k}"
        toc.append(f'<li><a href="#{anchor}">{html.escape(name)}</a></li>')
        parts.append(f'<section id="{anchor}"><h2>{html.escape(name)}</h2>\n{_table(name, rows)}</section>')
    esc = html.escape(title)
    nav = f"<nav><ol>{''.join(toc)}</ol></nav>" if len(toc) > 1 else ""
    return (
        '<!DOCTYPE html>\n<html lang="en">\n<head>\n<meta charset="utf-8">\n'
        '<meta name="viewport" content="width=device-width, initial-scale=1">\n'
        f"<title>{esc}</title>\n<style>{CSS}</style>\n</head>\n<body>\n<h1>{esc}</h1>\n{nav}\n"
        + "\n".join(parts)
        + "\n</body>\n</html>\n"
    )


def write_html(
    path: Path, title: str, sections: list[Section], tables: dict[str, list[list[str]]] | None = None
) -> None:
    """Write one self-contained HTML page, atomically.

    Parameters
    ----------
    path : pathlib.Path
        The file to write; its folder must exist. An existing file is replaced.
    title : str
        Page title and top heading.
    sections : list of (str, list of str, list of pathlib.Path)
        Each section's heading, its paragraphs (one string each, plain text: it is
        escaped, not interpreted as HTML) and its figures (PNG, JPEG, GIF or SVG files,
        embedded as base64 data URIs), in the order given.
    tables : dict of str to list of list of str, optional
        Tables by name, each a list of rows whose first row is the header. A table whose
        name equals a section heading is shown in that section, between its paragraphs and
        its figures; the others follow the sections, each under its name as a heading.

    Raises
    ------
    FileNotFoundError
        If the folder of ``path`` or a figure does not exist.
    ValueError
        If a section is malformed or a figure has an unsupported type.
    """
    path = Path(path)
    if not path.parent.is_dir():
        raise FileNotFoundError(f"write_html: folder {path.parent} does not exist")
    text = render_html(title, sections, tables)  # everything that can fail, before any file is touched
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            fh.write(text)
            fh.flush()
            os.fsync(fh.fileno())
        os.chmod(tmp, 0o644)  # mkstemp makes it private; a report is meant to be read by others
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


# ----------------------------------------------------------------------------------------- a diagnosis
def _f(v: float | None, spec: str) -> str:
    return "-" if v is None else format(v, spec)


def _error_table(a: FailureAnalysis) -> Table:
    gaps = any(e.gaps for e in a.experiments)  # a column only where some track has gaps
    head = ["experiment", "role", "f [Hz]", "a [m]", "b [rad]", "heading [rad]", "error [%]", "floor [%]"]
    rows = [head + ["excess [points]", "rms r / rms noise"] + (["gaps [s]"] if gaps else [])]
    for e in a.experiments:
        row = [e.name, e.role, f"{e.frequency_hz:g}", _f(e.amplitude_m, "g"), f"{e.bias_rad:g}"]
        row += [f"{e.heading0_rad:g}", f"{e.error_percent:.2f}", f"{e.noise_floor_percent:.2f}"]
        row += [f"{e.excess_points:+.2f}", _f(e.rms_ratio, ".2f")]
        if gaps:
            row.append(", ".join(f"{g0:.2f}-{g1:.2f}" for g0, g1 in e.gaps or ()) or "-")
        rows.append(row)
    o = a.overall
    last = ["all identify", "", "", "", "", "", f"{o.error_percent:.2f}", f"{o.noise_floor_percent:.2f}"]
    rows.append(last + [f"{o.excess_points:+.2f}", ""] + ([""] if gaps else []))
    return rows


def _trend_table(a: FailureAnalysis) -> Table:
    rows = [["variable", "slope [points/unit]", "SE", "slope / SE", "p", "significant"]]
    for key, tr in a.trends.variables().items():
        label, unit = VARIABLES[key]
        significant = ("yes" if tr.significant else "no") if tr.varied else "not varied"
        rows.append(
            [
                f"{label} [{unit}]",
                _f(tr.slope, "+.3g"),
                _f(tr.se, ".3g"),
                _f(tr.t, "+.2f"),
                _f(tr.p, ".2g"),
                significant,
            ]
        )
    return rows


def _harmonic_table(a: FailureAnalysis) -> Table:
    orders = a.harmonics.orders
    rows = [["experiment"] + [f"{k} f: z (A [m/s])" for k in orders]]
    for h in a.harmonics.experiments:
        cells = {
            o.k: ("-" if o.z is None else f"{o.z:.1f}{'*' if o.significant else ''} ({o.amplitude:.2g})")
            for o in h.orders
        }
        rows.append([h.name] + [cells.get(k, "-") for k in orders])
    rows.append(["combined p"] + [_f(o.p, ".2g") for o in a.harmonics.overall])
    return rows


def _whiteness_table(a: FailureAnalysis) -> Table:
    rows = [["experiment", "step [s]", "n", "lags", "Q", "p", "white"]]
    for w in a.whiteness.experiments:
        if w.p is None:
            rows.append([w.name, "", "", "", "", "", w.skipped])
            continue
        white = "yes" if w.white else "no"
        rows.append([w.name, f"{w.step_s:.3g}", str(w.n), str(w.lags), f"{w.statistic:.1f}", f"{w.p:.2g}", white])
    return rows


def _turn_table(a: FailureAnalysis) -> Table:
    rows = [
        ["experiment", "R meas [m]", "R sim [m]", "R error [%]", "rate meas [rad/s]", "rate sim [rad/s]"]
        + ["rate error [%]"]
    ]
    for t in a.turns:
        rows.append(
            [
                t.name,
                _f(t.radius_meas_m, ".3g"),
                _f(t.radius_sim_m, ".3g"),
                _f(t.radius_error_percent, "+.1f"),
                _f(t.heading_rate_meas, "+.3g"),
                _f(t.heading_rate_sim, "+.3g"),
                _f(t.heading_rate_error_percent, "+.1f"),
            ]
        )
    return rows


def report_tables(analysis: FailureAnalysis) -> dict[str, Table]:
    """Tables for ``write_html``, named like the sections of ``report_sections``."""
    out = {
        "Error against the noise floor": _error_table(analysis),
        "Error against the experiments' settings": _trend_table(analysis),
        "Residual at harmonics of the beat frequency": _harmonic_table(analysis),
        "Whiteness of the residual": _whiteness_table(analysis),
    }
    if analysis.turns:
        out["Turns"] = _turn_table(analysis)
    return out


def report_sections(
    analysis: FailureAnalysis,
    figures: list[Path],
    said: FailureSentences | None = None,
    comparison: Section | None = None,
) -> list[Section]:
    """Sections for ``write_html``: the verdict first, then one per test with its figures.

    Parameters
    ----------
    figures : list of pathlib.Path
        What ``figures.plots`` returned; each goes to its section by file name.
    said : FailureSentences, optional
        The analysis's sentences, if already made (``sentences.failure_sentences``).
    comparison : Section, optional
        The before/after figures of the refits (``comparison.refit_section``), shown right
        after the verdict: a reader sees the error fall before the tests that found why.
    """
    by = {Path(p).stem: Path(p) for p in figures}

    def fig(*names: str) -> list[Path]:
        return [by[n] for n in names if n in by]

    s = said or failure_sentences(analysis)
    error_note = (
        "Error: mean |v_meas - v_sim| over mean v_meas; noise floor: the error the true model "
        "would show on this data; excess = error - floor, in percentage points."
    )
    trend_note = f"Least-squares slope of the excess over all runs; significant when the t-test gives p < {TREND_P:g}."
    harmonic_note = f"z = amplitude / noise level at neighbouring non-harmonic frequencies; * marks p < {HARMONIC_P:g}."
    residual_note = "r = v_meas - v_sim. The grey band is ±2 std of the measurement noise on the speed."
    sections = [
        ("Verdict", verdict(analysis, s), []),
        *([comparison] if comparison is not None else []),
        ("Error against the noise floor", [*s.error, error_note], fig("failure_errors")),
        ("Error against the experiments' settings", [*s.trends, trend_note], fig("failure_trends")),
        ("Residual speed over time", [residual_note], fig("failure_residuals")),
        (
            "Residual at harmonics of the beat frequency",
            [x for x in s.harmonics if x != HARMONIC_ODD] + [HARMONIC_NOTE, harmonic_note],  # the full note follows
            fig("failure_phase", "failure_harmonics"),
        ),
        ("Whiteness of the residual", [*s.whiteness, WHITENESS_TEXT], fig("failure_whiteness")),
    ]
    if analysis.turns:
        sections.append(("Turns", s.turns, fig("failure_turns")))
    sections.append(("Parameters on a bound", s.at_bound or ["No parameter sits on a bound."], []))
    return sections


def ranking_table(record: Diagnosis) -> Table:
    """The ranking of the missing effect: predicted gain, errors, Delta AIC, distinguishability."""
    head = ["effect", "predicted gain [pts]", "error before [%]", "error after [%]", "Delta AIC"]
    rows = [head + ["distinguishable (P detect)", "absorbed by"]]
    for r in record.ranking:
        after = f"{r.error_after_percent:.2f}" + ("" if r.refitted else " (predicted)")
        daic = "-" if r.delta_aic is None else f"{r.delta_aic:.1f}"
        distinguishable = ("yes" if r.distinguishable else "no") + f" ({r.detection_probability:.2f})"
        rows.append(
            [
                r.effect,
                f"{r.predicted_gain:+.2f}",
                f"{r.error_before_percent:.2f}",
                after,
                daic,
                distinguishable,
                ", ".join(r.absorbed_by) or "-",
            ]
        )
    return rows


__all__ = ["ranking_table", "render_html", "report_sections", "report_tables", "write_html"]
