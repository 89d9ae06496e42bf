"""The HTML report of a gazelog run: every figure and table of a study, with the paper's numbers beside ours.

A report is a title and a list of :class:`Section` s, each a list of blocks (:class:`Paragraph`,
:class:`Figure`, :class:`Table`, :class:`KeyValues`, :class:`Check`); :func:`render_report` turns
them into one static HTML document and :func:`write_report` puts it on disk atomically. Later
analyses add their own sections; this module knows nothing about what they contain.

The document is self-contained on purpose: it has to open from disk in any browser with no
network (no CDN, no web fonts, no scripts, all CSS inline) and survive being mailed or archived
as a single file, so each figure's PNG is embedded as a ``data:`` URI. The print-quality SVG of a
figure and the CSV behind a table stay files next to the report and are linked relatively, so
the folder can be moved as a whole and the numbers can be taken as they were computed.
"""

from __future__ import annotations

import base64
import html
import math
import numbers
import os
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any
from urllib.parse import quote

import numpy as np
import pandas as pd

from gazelog.atomic import write_text
from gazelog.errors import InvalidDataError, MissingFileError, UsageError

__all__ = ["Block", "Check", "Figure", "KeyValues", "Paragraph", "Section", "Table", "render_report", "write_report"]

_SECTION_ID = re.compile(r"[a-z][a-z0-9-]*")
_PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
_MISSING = "–"


@dataclass(frozen=True)
class Paragraph:
    """Plain text (escaped, never HTML); a blank line starts a new paragraph."""

    text: str


@dataclass(frozen=True)
class Figure:
    """A figure: the PNG is embedded; the PNG and, when given, the SVG file are linked too."""

    title: str
    png: Path
    svg: Path | None = None
    caption: str = ""


# eq=False: a DataFrame has no truth value, so field-wise equality and hashing would raise;
# identity is the only equality a table block needs.
@dataclass(frozen=True, eq=False)
class Table:
    """A table; ``formats`` maps a column to a format spec such as ``"{:.3f}"`` or ``"{:.1%}"``."""

    title: str
    frame: pd.DataFrame
    caption: str = ""
    formats: Mapping[str, str] = field(default_factory=dict)
    csv: Path | None = None


@dataclass(frozen=True)
class KeyValues:
    """A two-column table of names and values (settings, counts, versions)."""

    title: str
    items: Sequence[tuple[str, str]]


@dataclass(frozen=True)
class Check:
    """A finding: ``passed`` True (✓), False (✗) or None (–, not applicable)."""

    text: str
    passed: bool | None
    detail: str = ""


Block = Paragraph | Figure | Table | KeyValues | Check


@dataclass(frozen=True)
class Section:
    """A titled part of the report; ``id`` is its anchor (``^[a-z][a-z0-9-]*$``, unique in a report)."""

    id: str
    title: str
    blocks: tuple[Block, ...]
    intro: str = ""


# No url(), @import or font files: the report must render identically offline.
_CSS = """
:root { color-scheme: light; --ink: #1d2329; --muted: #5b6670; --rule: #d5dbe0; --zebra: #f3f5f7; }
* { box-sizing: border-box; }
body { margin: 0 auto; max-width: 1100px; padding: 1.5rem 1.25rem 3rem; color: var(--ink); background: #fff;
  font: 16px/1.5 system-ui, -apple-system, "Segoe UI", Roboto, "Helvetica Neue", Arial, sans-serif; }
header { border-bottom: 2px solid var(--ink); margin-bottom: 1rem; } a { color: #0b5cad; }
h1 { font-size: 1.8rem; margin: 0 0 .25rem; } h3 { font-size: 1.1rem; margin: 1.25rem 0 .4rem; }
h2 { font-size: 1.4rem; margin: 2rem 0 .5rem; border-bottom: 1px solid var(--rule); }
.subtitle { font-size: 1.1rem; margin: 0 0 .25rem; }
.generated, .caption, .detail, .files { color: var(--muted); font-size: .9rem; }
nav.toc { background: var(--zebra); padding: .5rem 1rem; border-radius: 4px; }
nav.toc h2 { font-size: 1rem; margin: .25rem 0; border: 0; } nav.toc ol { margin: .25rem 0; }
figure { margin: 1rem 0; break-inside: avoid; } figcaption { margin-top: .3rem; }
figure img { display: block; max-width: 100%; height: auto; border: 1px solid var(--rule); }
.table-wrap { overflow-x: auto; margin: .5rem 0; } table { border-collapse: collapse; font-size: .92rem; }
th, td { padding: .25rem .6rem; border-bottom: 1px solid var(--rule); text-align: left; vertical-align: top; }
thead th { border-bottom: 2px solid var(--ink); } tbody tr:nth-child(even) { background: var(--zebra); }
.num { text-align: right; font-variant-numeric: tabular-nums; } table.kv th { font-weight: 600; }
.check { margin: .3rem 0; } .check .mark { display: inline-block; width: 1.4em; font-weight: 700; }
.pass .mark { color: #1a7f37; } .fail .mark { color: #c62828; } .na .mark { color: #6b7280; }
@media print {
  body { max-width: none; padding: 0; font-size: 11pt; } .files { display: none; }
  nav.toc { background: none; border: 1px solid var(--rule); } a { color: inherit; text-decoration: none; }
  h2, h3 { break-after: avoid; } table, .check { break-inside: avoid; }
  * { -webkit-print-color-adjust: exact; print-color-adjust: exact; }
}
"""


def _esc(text: str) -> str:
    return html.escape(str(text), quote=True)


def _paragraphs(text: str, cls: str = "") -> list[str]:
    attr = f' class="{cls}"' if cls else ""
    return [f"<p{attr}>{_esc(p.strip())}</p>" for p in re.split(r"\n[ \t]*\n", text) if p.strip()]


def _href(target: Path, base: Path, what: str) -> str:
    # A broken link in an archived report is worse than no report: refuse it while the caller can fix it.
    if not target.is_file():
        raise MissingFileError(f"{what}: file not found", path=target)
    try:
        rel = Path(os.path.relpath(os.path.abspath(target), os.path.abspath(base))).as_posix()
    except ValueError:  # another drive on Windows: no relative path exists
        return _esc(Path(os.path.abspath(target)).as_uri())
    return _esc(quote(rel))


def _is_missing(value: Any) -> bool:
    return value is None or bool(pd.api.types.is_scalar(value) and pd.isna(value))


def _cell(value: Any, spec: str | None, where: str) -> tuple[str, bool]:
    """The cell's text and whether it is a number (right-aligned)."""
    if _is_missing(value):
        return _MISSING, False
    is_bool = isinstance(value, bool | np.bool_)
    number = isinstance(value, numbers.Number) and not is_bool
    if spec is not None:
        try:
            return spec.format(value), number
        except (ValueError, TypeError, IndexError, KeyError) as exc:
            raise InvalidDataError(where, found=repr(value), expected=f"a value the format {spec!r} accepts") from exc
    if is_bool:
        return ("✓" if value else "✗"), False
    if isinstance(value, numbers.Integral):
        return str(int(value)), True
    if isinstance(value, numbers.Real):
        return f"{float(value):.4g}", True
    return str(value), number


def _title(title: str) -> str:
    return f"<h3>{_esc(title)}</h3>" if title else ""


def _figure(fig: Figure, base: Path) -> str:
    where = f"figure {fig.title!r}"
    try:
        data = fig.png.read_bytes()
    except FileNotFoundError as exc:
        raise MissingFileError(f"{where}: PNG file not found", path=fig.png) from exc
    if not data.startswith(_PNG_SIGNATURE):
        raise InvalidDataError(f"{where} ({fig.png})", found="a file without the PNG signature", expected="a PNG")
    uri = "data:image/png;base64," + base64.b64encode(data).decode("ascii")
    links = [f'<a href="{_href(fig.png, base, where)}">PNG</a>']
    if fig.svg is not None:
        links.append(f'<a href="{_href(fig.svg, base, where)}">SVG</a>')
    caption = "".join(_paragraphs(fig.caption, "caption"))
    return (
        f'<figure>{_title(fig.title)}<img src="{uri}" alt="{_esc(fig.title)}">'
        f'<figcaption>{caption}<p class="files">{" · ".join(links)}</p></figcaption></figure>'
    )


def _table(tab: Table, base: Path) -> str:
    where = f"table {tab.title!r}"
    # A meaningful index (a groupby's keys, a session id) is data too; only a plain 0..n-1 one is dropped.
    frame = tab.frame if isinstance(tab.frame.index, pd.RangeIndex) else tab.frame.reset_index()
    names = [str(c) for c in frame.columns]
    unknown = sorted(set(tab.formats) - set(names))
    if unknown:
        raise InvalidDataError(f"{where} formats", found=unknown, expected=f"columns of the table ({names})")
    numeric = [
        pd.api.types.is_numeric_dtype(frame.dtypes.iloc[j]) and not pd.api.types.is_bool_dtype(frame.dtypes.iloc[j])
        for j in range(len(names))
    ]
    num = ' class="num"'
    head = "".join(f'<th scope="col"{num if n else ""}>{_esc(c)}</th>' for c, n in zip(names, numeric, strict=True))
    rows = []
    for row in frame.itertuples(index=False, name=None):
        cells = []
        for j, value in enumerate(row):
            text, number = _cell(value, tab.formats.get(names[j]), f"{where} column {names[j]!r}")
            cls = num if number or numeric[j] else ""
            cells.append(f"<td{cls}>{_esc(text)}</td>")
        rows.append(f"<tr>{''.join(cells)}</tr>")
    parts = [_title(tab.title), '<div class="table-wrap"><table>']
    parts += [f"<thead><tr>{head}</tr></thead><tbody>{''.join(rows)}</tbody></table></div>"]
    parts += _paragraphs(tab.caption, "caption")
    if tab.csv is not None:
        parts.append(f'<p class="files"><a href="{_href(tab.csv, base, where)}">CSV</a></p>')
    return "".join(parts)


def _key_values(kv: KeyValues) -> str:
    rows = "".join(f'<tr><th scope="row">{_esc(k)}</th><td>{_esc(v)}</td></tr>' for k, v in kv.items)
    return f'{_title(kv.title)}<div class="table-wrap"><table class="kv"><tbody>{rows}</tbody></table></div>'


def _check(check: Check) -> str:
    # The mark is a symbol, not only a colour, so the verdict survives black-and-white printing.
    if check.passed is None:
        cls, mark, label = "na", _MISSING, "not applicable"
    elif check.passed:
        cls, mark, label = "pass", "✓", "passed"
    else:
        cls, mark, label = "fail", "✗", "failed"
    detail = f' <span class="detail">{_esc(check.detail)}</span>' if check.detail else ""
    return (
        f'<p class="check {cls}"><span class="mark" title="{label}">{mark}</span>'
        f'<span class="text">{_esc(check.text)}</span>{detail}</p>'
    )


def _block(block: Block, base: Path) -> str:
    if isinstance(block, Paragraph):
        return "".join(_paragraphs(block.text))
    if isinstance(block, Figure):
        return _figure(block, base)
    if isinstance(block, Table):
        return _table(block, base)
    if isinstance(block, KeyValues):
        return _key_values(block)
    if isinstance(block, Check):
        return _check(block)
    # Unreachable for typed callers; an untyped one gets a named error rather than an AssertionError.
    raise InvalidDataError(
        "report block", found=type(block).__name__, expected="Paragraph, Figure, Table, KeyValues or Check"
    )


def _validate_ids(sections: Sequence[Section]) -> None:
    seen: set[str] = set()
    for s in sections:
        if not isinstance(s.id, str) or not _SECTION_ID.fullmatch(s.id):
            raise InvalidDataError(f"section {s.title!r} id", found=repr(s.id), expected="^[a-z][a-z0-9-]*$")
        if s.id in seen:
            raise InvalidDataError(f"section {s.title!r} id", found=repr(s.id), expected="an id unique in the report")
        seen.add(s.id)


def render_report(
    title: str, sections: Sequence[Section], *, base: Path, subtitle: str = "", generated: str = ""
) -> str:
    """The report as one HTML document; links to files are relative to ``base``, the report's folder."""
    _validate_ids(sections)
    toc = "".join(f'<li><a href="#{s.id}">{_esc(s.title)}</a></li>' for s in sections)
    body = []
    for s in sections:
        blocks = "".join(_block(b, base) for b in s.blocks)
        intro = "".join(_paragraphs(s.intro, "intro"))
        body.append(f'<section id="{s.id}">\n<h2>{_esc(s.title)}</h2>\n{intro}{blocks}\n</section>')
    header = [f"<h1>{_esc(title)}</h1>"]
    if subtitle:
        header.append(f'<p class="subtitle">{_esc(subtitle)}</p>')
    if generated:
        header.append(f'<p class="generated">{_esc(generated)}</p>')
    nav = f'<nav class="toc"><h2>Contents</h2><ol>{toc}</ol></nav>' if sections else ""
    return (
        '<!DOCTYPE html>\n<html lang="en">\n<head>\n<meta charset="utf-8">\n'
        '<meta name="viewport" content="width=device-width, initial-scale=1">\n'
        f"<title>{_esc(title)}</title>\n<style>{_CSS}</style>\n</head>\n<body>\n"
        f"<header>{''.join(header)}</header>\n{nav}\n<main>\n" + "\n".join(body) + "\n</main>\n</body>\n</html>\n"
    )


def write_report(
    path: Path,
    title: str,
    sections: Sequence[Section],
    *,
    subtitle: str = "",
    generated: str = "",
    overwrite: bool = False,
) -> Path:
    """Render and write the report to ``path`` atomically (through ``<name>.tmp``); returns ``path``.

    Links are relative to ``path``'s folder, which is created if needed. An existing file is only
    replaced with ``overwrite=True``; on any failure neither a partial report nor the tmp file remains.
    """
    path = Path(path)
    if path.exists() and not overwrite:
        raise UsageError("the report exists (pass overwrite=True)", path=path)
    # Rendering first means a missing figure fails before anything touches the disk.
    text = render_report(title, sections, base=path.parent, subtitle=subtitle, generated=generated)
    path.parent.mkdir(parents=True, exist_ok=True)
    return write_text(path, text)


#: How a check or a yes/no cell reads in text: held, failed, not decided.
MARKS = {True: "✓", False: "✗", None: "–"}


def plus_minus(mean: float, std: float, fmt: str) -> str:
    """``mean ± std`` in ``fmt``; the mean alone when the std is undefined (one value), a dash
    when the mean is."""
    if not math.isfinite(mean):
        return "–"
    return f"{fmt.format(mean)} ± {fmt.format(std)}" if math.isfinite(std) else fmt.format(mean)


def markdown_table(frame: pd.DataFrame, floats: str = "{:.1f}") -> str:
    """``frame`` as a GitHub markdown table (for the ``summary.md`` beside a report): floats in
    ``floats``, NaN and None as "–", booleans as ✓ / ✗."""
    cols = [str(c) for c in frame.columns]
    lines = ["| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
    for row in frame.itertuples(index=False):
        cells = []
        for v in row:
            if v is None or (isinstance(v, float) and math.isnan(v)):
                cells.append("–")
            elif isinstance(v, bool | np.bool_):
                cells.append(MARKS[bool(v)])
            elif isinstance(v, float):
                cells.append(floats.format(v))
            else:
                cells.append(str(v))
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"
