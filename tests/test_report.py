"""The HTML report builder: a balanced, self-contained document that opens offline.

Figures are real matplotlib PNG/SVG files and the table mixes floats, NaN, ints, bools and
hostile strings, so escaping, formatting, embedding and relative links are checked on what the
analyses will actually hand over.
"""

from __future__ import annotations

import base64
import os
from dataclasses import dataclass
from html.parser import HTMLParser
from pathlib import Path
from urllib.parse import unquote

import numpy as np
import pandas as pd
import pytest
from conftest import browser_dom

from gazelog.errors import InvalidDataError, MissingFileError, UsageError
from gazelog.report import (
    Check,
    Figure,
    KeyValues,
    Paragraph,
    Section,
    Table,
    render_report,
    write_report,
)

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
VOID = {"area", "base", "br", "col", "embed", "hr", "img", "input", "link", "meta", "source", "track", "wbr"}


class TagChecker(HTMLParser):
    """Collects tags and attributes; every non-void element must be closed, in order."""

    def __init__(self) -> None:
        super().__init__(convert_charrefs=True)
        self.stack: list[str] = []
        self.starts: list[tuple[str, dict[str, str | None]]] = []
        self.problems: list[str] = []
        self.text: list[str] = []

    def handle_starttag(self, tag: str, attrs: list[tuple[str, str | None]]) -> None:
        self.starts.append((tag, dict(attrs)))
        if tag not in VOID:
            self.stack.append(tag)

    def handle_startendtag(self, tag: str, attrs: list[tuple[str, str | None]]) -> None:
        self.starts.append((tag, dict(attrs)))
        if tag not in VOID:
            self.problems.append(f"self-closed non-void <{tag}/>")

    def handle_endtag(self, tag: str) -> None:
        if tag in VOID:
            self.problems.append(f"end tag for void <{tag}>")
        elif not self.stack or self.stack[-1] != tag:
            self.problems.append(f"</{tag}> closes {self.stack[-1:] or 'nothing'}")
        else:
            self.stack.pop()

    def handle_data(self, data: str) -> None:
        self.text.append(data)

    def attrs(self, tag: str) -> list[dict[str, str | None]]:
        return [a for t, a in self.starts if t == tag]


def parse(document: str) -> TagChecker:
    checker = TagChecker()
    checker.feed(document)
    checker.close()
    assert checker.problems == []
    assert checker.stack == [], f"unclosed: {checker.stack}"
    return checker


def make_figure(folder: Path, name: str) -> tuple[Path, Path]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    folder.mkdir(parents=True, exist_ok=True)
    fig, ax = plt.subplots(figsize=(3, 2))
    ax.plot([0, 1, 2], [0, 1, 4], "o-")
    ax.set_title(name)
    png, svg = folder / f"{name}.png", folder / f"{name}.svg"
    fig.savefig(png, dpi=60)
    fig.savefig(svg)
    plt.close(fig)
    return png, svg


def make_frame() -> pd.DataFrame:
    return pd.DataFrame(
        {
            "measure": ["<script>alert(1)</script>", "gaze & hand", "plain"],
            "ours": [0.123456789, float("nan"), 12345.678],
            "paper": [0.125, 0.5, None],
            "n": [12, 7, 1000000],
            "share": [0.125, 0.5, 1.0],
            "ok": [True, False, True],
        }
    )


@dataclass(frozen=True)
class Study:
    out: Path
    png: Path
    svg: Path
    png2: Path
    svg2: Path
    csv: Path
    sections: list[Section]

    def render(self) -> str:
        return render_report(
            "Demo report", self.sections, base=self.out, subtitle="handover study", generated="gazelog 0.1.0, seed 0"
        )


@pytest.fixture
def study(tmp_path: Path) -> Study:
    """Two figures (one in a sub-folder, one outside the report's folder), a CSV and two sections."""
    out = tmp_path / "out"
    png, svg = make_figure(out / "figures", "lags")
    png2, svg2 = make_figure(tmp_path / "elsewhere", "kappa")
    csv = out / "tables" / "results data.csv"
    csv.parent.mkdir(parents=True)
    frame = make_frame()
    frame.to_csv(csv, index=False)
    table = Table("Ours vs paper", frame, caption="Paper values from table 2.", formats={"share": "{:.1%}"}, csv=csv)
    sections = [
        Section(
            "sync",
            "Clock synchronisation",
            (
                Paragraph("First paragraph.\n\nSecond & <b>bold</b> paragraph."),
                Figure("Window lags", png, svg, caption="Lag minus fit, per window."),
                KeyValues("Settings", [("seed", "0"), ("method <x>", "cross-correlation & drift")]),
            ),
            intro="How the clocks were placed.",
        ),
        Section(
            "results-2",
            "Results vs paper",
            (
                table,
                Figure("Agreement", png2, svg2),
                Check("offsets within 1 ms", True, detail="max 0.4 ms"),
                Check("kappa above 0.8", False, detail="0.71"),
                Check("haptic drift", None),
            ),
        ),
    ]
    return Study(out, png, svg, png2, svg2, csv, sections)


def test_document_is_balanced_with_a_toc_to_every_section(study: Study) -> None:
    doc = study.render()
    assert doc.startswith("<!DOCTYPE html>")
    checker = parse(doc)
    section_ids = [a["id"] for a in checker.attrs("section")]
    assert section_ids == ["sync", "results-2"]
    toc = [a["href"] for a in checker.attrs("a") if (a["href"] or "").startswith("#")]
    assert toc == ["#sync", "#results-2"]
    assert '<meta charset="utf-8">' in doc
    text = " ".join(checker.text)
    for shown in ("Demo report", "handover study", "gazelog 0.1.0, seed 0", "Clock synchronisation", "Results"):
        assert shown in text
    # Blank lines split paragraphs; the caller's markup stays text.
    assert "<p>First paragraph.</p><p>Second &amp; &lt;b&gt;bold&lt;/b&gt; paragraph.</p>" in doc


def test_nothing_is_fetched_from_the_network(study: Study) -> None:
    doc = study.render()
    checker = parse(doc)
    for _, attrs in checker.starts:
        for key in ("src", "href"):
            value = attrs.get(key) or ""
            assert not value.lower().startswith(("http://", "https://", "//")), value
    assert checker.attrs("script") == []
    assert checker.attrs("link") == []
    assert "<script src" not in doc.lower()
    assert "@import" not in doc
    assert "url(" not in doc
    # No caller text here has a URL, so none may appear at all.
    assert "http://" not in doc
    assert "https://" not in doc


def test_a_url_in_caller_text_is_text_not_a_link(tmp_path: Path) -> None:
    doc = render_report(
        "t", [Section("a", "A", (Paragraph('see https://example.org/"x" <a href="https://evil">'),))], base=tmp_path
    )
    checker = parse(doc)
    assert all(not (a["href"] or "").startswith("http") for a in checker.attrs("a"))
    assert "https://example.org/&quot;x&quot; &lt;a href=&quot;https://evil&quot;&gt;" in doc


def test_images_are_the_png_files_embedded(study: Study) -> None:
    checker = parse(study.render())
    imgs = checker.attrs("img")
    assert len(imgs) == 2
    prefix = "data:image/png;base64,"
    for img, png in zip(imgs, (study.png, study.png2), strict=True):
        src = img["src"] or ""
        assert src.startswith(prefix)
        data = base64.b64decode(src[len(prefix) :], validate=True)
        assert data.startswith(PNG_SIGNATURE)
        assert data == png.read_bytes()
    assert [img["alt"] for img in imgs] == ["Window lags", "Agreement"]


def test_file_links_are_relative_and_resolve(study: Study) -> None:
    checker = parse(study.render())
    out = study.out
    links = {a["href"] or "" for a in checker.attrs("a") if not (a["href"] or "").startswith("#")}
    resolved = set()
    for href in links:
        assert not os.path.isabs(href), href
        assert ":" not in href, href
        assert "\\" not in href, href
        resolved.add((out / unquote(href)).resolve())
    expected = (study.png, study.svg, study.png2, study.svg2, study.csv)
    assert resolved == {p.resolve() for p in expected}
    # The figure outside the report's folder is reached through "..", the CSV's space is quoted.
    assert "../elsewhere/kappa.svg" in links
    assert "tables/results%20data.csv" in links


def test_cells_are_escaped_and_formatted(study: Study) -> None:
    doc = study.render()
    assert "<script>" not in doc
    assert "&lt;script&gt;alert(1)&lt;/script&gt;" in doc
    assert "gaze &amp; hand" in doc
    assert doc.count('<td class="num">–</td>') == 2  # the NaN and the None
    assert ">12.5%</td>" in doc
    assert ">50.0%</td>" in doc
    assert ">100.0%</td>" in doc
    assert '<td class="num">0.1235</td>' in doc  # four significant digits
    assert '<td class="num">1.235e+04</td>' in doc
    assert '<td class="num">1000000</td>' in doc  # ints as they are
    assert "<td>✓</td>" in doc
    assert "<td>✗</td>" in doc
    assert '<th scope="col" class="num">ours</th>' in doc
    assert '<th scope="col">measure</th>' in doc


def test_every_caller_string_is_escaped(tmp_path: Path) -> None:
    png, _ = make_figure(tmp_path, "f")
    bad = "<i>&x</i>"
    frame = pd.DataFrame({bad: [1.5]})
    sections = [
        Section(
            "s",
            bad,
            (
                Figure(bad, png, caption=bad),
                Table(bad, frame, caption=bad, formats={bad: "{:.2f}"}),
                KeyValues(bad, [(bad, bad)]),
                Check(bad, True, detail=bad),
            ),
            intro=bad,
        )
    ]
    doc = render_report(bad, sections, base=tmp_path, subtitle=bad, generated=bad)
    assert "<i>" not in doc
    # title tag, h1, subtitle, generated, toc, h2, intro, figure h3 + alt + caption, table h3 + column + caption,
    # key-values h3 + key + value, check text + detail
    assert doc.count("&lt;i&gt;&amp;x&lt;/i&gt;") == 18
    assert ">1.50</td>" in doc
    parse(doc)


def test_checks_show_their_verdict(study: Study) -> None:
    doc = study.render()
    assert '<p class="check pass"><span class="mark" title="passed">✓</span>' in doc
    assert '<p class="check fail"><span class="mark" title="failed">✗</span>' in doc
    assert '<p class="check na"><span class="mark" title="not applicable">–</span>' in doc
    assert '<span class="detail">max 0.4 ms</span>' in doc


def test_a_meaningful_index_is_shown_and_numpy_scalars_format(tmp_path: Path) -> None:
    frame = pd.DataFrame({"kappa": np.array([0.81234, 0.7], dtype=np.float32), "n": np.array([3, 4], dtype=np.int64)})
    frame.index = pd.Index(["p01", "p02"], name="participant")
    frame["flag"] = pd.array([True, None], dtype="boolean")
    doc = render_report("t", [Section("t", "T", (Table("by participant", frame),))], base=tmp_path)
    parse(doc)
    assert '<th scope="col">participant</th>' in doc
    assert "<td>p01</td>" in doc
    assert '<td class="num">0.8123</td>' in doc
    assert '<td class="num">3</td>' in doc
    assert "<td>✓</td><" in doc
    assert "<td>–</td>" in doc


def test_table_errors_name_the_table(tmp_path: Path) -> None:
    frame = pd.DataFrame({"x": ["a"]})
    with pytest.raises(InvalidDataError, match="table 'T' formats"):
        render_report("t", [Section("t", "T", (Table("T", frame, formats={"y": "{:.1f}"}),))], base=tmp_path)
    with pytest.raises(InvalidDataError, match="table 'T' column 'x'"):
        render_report("t", [Section("t", "T", (Table("T", frame, formats={"x": "{:.1f}"}),))], base=tmp_path)


def test_write_report_refuses_then_overwrites(study: Study) -> None:
    out, sections = study.out, study.sections
    path = out / "report.html"
    path.write_text("old", encoding="utf-8")
    with pytest.raises(UsageError, match=r"exists \(pass overwrite=True\)") as info:
        write_report(path, "Demo", sections)
    assert info.value.path == path
    assert path.read_text(encoding="utf-8") == "old"
    assert write_report(path, "Demo", sections, overwrite=True) == path
    written = path.read_bytes().decode("utf-8")
    assert written == render_report("Demo", sections, base=out)
    assert not path.with_name("report.html.tmp").exists()
    assert sorted(p.name for p in out.iterdir()) == ["figures", "report.html", "tables"]


def test_write_report_creates_a_new_file(study: Study, tmp_path: Path) -> None:
    sections = study.sections
    path = tmp_path / "new" / "report.html"
    write_report(path, "Ünïcode – report", sections)
    text = path.read_text(encoding="utf-8")
    assert "<title>Ünïcode – report</title>" in text
    parse(text)
    assert list(path.parent.iterdir()) == [path]


def test_a_missing_png_fails_before_anything_is_written(tmp_path: Path) -> None:
    missing = tmp_path / "figures" / "gone.png"
    sections = [Section("a", "A", (Paragraph("x"), Figure("Gaze cues", missing)))]
    path = tmp_path / "report.html"
    with pytest.raises(MissingFileError, match="Gaze cues") as info:
        write_report(path, "t", sections)
    assert info.value.path == missing
    assert "gone.png" in str(info.value)
    assert list(tmp_path.iterdir()) == []


def test_a_missing_svg_or_csv_is_refused(tmp_path: Path) -> None:
    png, _ = make_figure(tmp_path, "f")
    with pytest.raises(MissingFileError, match="figure 'F'"):
        render_report("t", [Section("a", "A", (Figure("F", png, tmp_path / "no.svg"),))], base=tmp_path)
    table = Table("T", pd.DataFrame({"x": [1]}), csv=tmp_path / "no.csv")
    with pytest.raises(MissingFileError, match="table 'T'"):
        render_report("t", [Section("a", "A", (table,))], base=tmp_path)


def test_a_file_that_is_not_a_png_is_refused(tmp_path: Path) -> None:
    fake = tmp_path / "fake.png"
    fake.write_text("<svg/>", encoding="utf-8")
    with pytest.raises(InvalidDataError, match="PNG"):
        render_report("t", [Section("a", "A", (Figure("F", fake),))], base=tmp_path)


@pytest.mark.parametrize("bad", ["", "Results", "1st", "a_b", "a b", "sync\n", "-a", "é"])
def test_a_bad_section_id_is_refused(tmp_path: Path, bad: str) -> None:
    path = tmp_path / "report.html"
    with pytest.raises(InvalidDataError, match="section 'S' id"):
        write_report(path, "t", [Section(bad, "S", ())])
    assert not path.exists()


def test_a_duplicate_section_id_is_refused(tmp_path: Path) -> None:
    with pytest.raises(InvalidDataError, match="unique"):
        render_report("t", [Section("a", "A", ()), Section("a", "S", ())], base=tmp_path)


def test_opens_in_a_browser_with_no_network(study: Study, tmp_path: Path) -> None:
    out, sections = study.out, study.sections
    path = write_report(out / "report.html", "Demo report", sections)
    dom = browser_dom(path, tmp_path / "profile")
    for title in ("Demo report", "Clock synchronisation", "Results vs paper"):
        assert title in dom
    for png in (study.png, study.png2):
        assert "data:image/png;base64," + base64.b64encode(png.read_bytes()).decode("ascii") in dom


def test_a_failed_write_leaves_no_tmp_file(tmp_path: Path) -> None:
    path = tmp_path / "report.html"
    path.mkdir()  # os.replace cannot put a file over a directory
    with pytest.raises(OSError):  # noqa: PT011 - the platform decides which OSError
        write_report(path, "t", [Section("a", "A", (Paragraph("x"),))], overwrite=True)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["report.html"]
    assert path.is_dir()


def test_an_unknown_block_is_refused(tmp_path: Path) -> None:
    section = Section("a", "A", ("just a string",))  # type: ignore[arg-type]
    with pytest.raises(InvalidDataError, match="report block: found str"):
        render_report("t", [section], base=tmp_path)
