"""One self-contained HTML page: headings, sentences, tables and figures, nothing fetched from elsewhere.

The page is meant to be mailed, archived or opened offline years later, so every image is
embedded as a base64 data URI, the style sheet is inline, and the page links to nothing
outside itself (only to its own sections). It is written to a temporary file beside the
target and moved into place, so a reader never sees half a page.
"""

from __future__ import annotations

import base64
import html
import os
import tempfile
from pathlib import Path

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


__all__ = ["render_html", "write_html"]
