"""End to end: the annotation tool's UI in real headless Chromium against the real server.

``gazelog annotate`` runs as a subprocess on a private copy of the small demo's dataset; the
browser (Debian's ``/usr/bin/chromium``, driven by Playwright, never downloaded) labels with the
hotkeys of docs/annotation-tool.md, and the labels API (asked directly, not through the UI) must
then hold exactly the runs the keys made.

Playwright's ``wait_for_function`` evaluates strings, which the tool's CSP (no ``unsafe-eval``)
refuses, so waits poll ``page.evaluate`` instead.
"""

from __future__ import annotations

import json
import queue
import re
import shutil
import signal
import subprocess
import sys
import threading
import time
import urllib.request
from pathlib import Path
from typing import Any
from urllib.parse import urlsplit

import pytest

SESSION = "pair1_rep1"
PARTICIPANT = "p1"
N_FRAMES = 2123
WIDTH = 640
CHROMIUM = "/usr/bin/chromium"
CHROMIUM_ARGS = [
    "--no-sandbox",
    "--disable-gpu",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--no-first-run",
]


# -- the server ------------------------------------------------------------------------------
def start_server(ds: Path, log: Path) -> tuple[subprocess.Popen[str], str]:
    """``gazelog annotate`` on a free port; its URL is the first line it prints."""
    cmd = [sys.executable, "-m", "gazelog", "annotate", str(ds), "--annotator", "alice", "--port", "0"]
    with log.open("w") as err:
        proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=err, text=True)
    lines: queue.Queue[str] = queue.Queue()

    def read() -> None:
        # The first line is the URL; the rest is drained so the pipe never fills up.
        assert proc.stdout is not None
        for line in proc.stdout:
            lines.put(line)
        lines.put("")

    threading.Thread(target=read, daemon=True).start()
    try:
        url = lines.get(timeout=60).strip()
    except queue.Empty:
        url = ""
    if not url.startswith("http://127.0.0.1:"):
        stop_server(proc)
        pytest.fail(f"gazelog annotate did not start: {url!r} {log.read_text()[-2000:]}")
    return proc, url if url.endswith("/") else url + "/"


def stop_server(proc: subprocess.Popen[str]) -> None:
    if proc.poll() is None:
        proc.send_signal(signal.SIGTERM)
        try:
            proc.wait(timeout=30)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()


class Api:
    """The HTTP API, asked directly."""

    def __init__(self, base: str) -> None:
        self.base = base.rstrip("/")
        self.stream = f"{self.base}/api/sessions/{SESSION}/{PARTICIPANT}"

    def get(self, path: str) -> Any:
        with urllib.request.urlopen(self.base + path, timeout=30) as res:
            return json.loads(res.read())

    def labels(self) -> dict[str, Any]:
        data: dict[str, Any] = self.get(f"/api/sessions/{SESSION}/{PARTICIPANT}/labels?annotator=alice")
        return data

    def post(self, route: str, body: dict[str, Any]) -> Any:
        req = urllib.request.Request(
            f"{self.stream}/{route}",
            data=json.dumps(body).encode(),
            headers={"Content-Type": "application/json", "Origin": self.base},
            method="POST",
        )
        with urllib.request.urlopen(req, timeout=30) as res:
            return json.loads(res.read())


# -- page helpers ------------------------------------------------------------------------------
def wait_until(page: Any, script: str, arg: Any = None, timeout: float = 15.0) -> Any:
    """Poll ``script`` (a JS function) until it returns something truthy; return that."""
    deadline = time.monotonic() + timeout
    while True:
        value = page.evaluate(script, arg)
        if value:
            return value
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out waiting for {script} ({arg!r})")
        time.sleep(0.03)


def pos(page: Any) -> int:
    return int(page.evaluate("() => document.getElementById('position').dataset.pos"))


def goto(page: Any, i: int) -> None:
    """Seek through the URL fragment (the UI follows ``#i=``)."""
    page.evaluate("(i) => { location.hash = `#i=${i}`; }", i)
    wait_until(page, "(i) => document.getElementById('position').dataset.pos === String(i)", i)


def wait_saved(page: Any, revision: int) -> None:
    """Until every edit is acknowledged and the layer is at ``revision``."""
    wait_until(
        page,
        """(rev) => document.getElementById('saving').textContent === 'all saved'
                && document.getElementById('progress-detail').textContent.endsWith(`revision ${rev}`)""",
        revision,
    )


def frame_loaded(page: Any) -> None:
    """Until the image of the current position is on screen."""
    wait_until(
        page,
        """() => {
          const f = document.getElementById('frame');
          const i = document.getElementById('position').dataset.pos;
          return i !== undefined && f.complete && f.naturalWidth > 0 && f.src.endsWith(`/frames/${i}.jpg`);
        }""",
    )


def per_frame(runs: list[list[Any]]) -> list[str | None]:
    codes: list[str | None] = [None] * N_FRAMES
    for start, stop, cue in runs:
        codes[start:stop] = [cue] * (stop - start)
    return codes


MOVED = "(p) => { const q = document.getElementById('position').dataset.pos; return q !== String(p) && q; }"

GAZE_PIXELS = """([x, y]) => {
  // Opaque pixels of the overlay within 6 % of its width around (x, y), in CSS-normalised units.
  const c = document.getElementById('gaze');
  const d = c.getContext('2d').getImageData(0, 0, c.width, c.height).data;
  const r = 0.06 * c.width, cx = x * c.width, cy = y * c.height;
  let count = 0;
  for (let py = Math.max(0, Math.floor(cy - r)); py < Math.min(c.height, cy + r); py++)
    for (let px = Math.max(0, Math.floor(cx - r)); px < Math.min(c.width, cx + r); px++)
      if (d[4 * (py * c.width + px) + 3] > 100) count++;
  return count;
}"""

TIMELINE_PIXELS = """(colors) => {
  // How many pixels of the timeline have each cue colour exactly, and how many differ from the
  // background: a blank or unpainted canvas has neither.
  const c = document.getElementById('timeline');
  const d = c.getContext('2d').getImageData(0, 0, c.width, c.height).data;
  const want = new Map(colors.map((h) => [parseInt(h.slice(1), 16), h]));
  const hits = {};
  let painted = 0;
  const bg = [d[0], d[1], d[2]];
  for (let k = 0; k < d.length; k += 4) {
    if (d[k] !== bg[0] || d[k + 1] !== bg[1] || d[k + 2] !== bg[2]) painted++;
    const h = want.get((d[k] << 16) | (d[k + 1] << 8) | d[k + 2]);
    if (h) hits[h] = (hits[h] ?? 0) + 1;
  }
  return {painted, total: d.length / 4, hits};
}"""


@pytest.fixture
def browser_page() -> Any:
    if shutil.which("chromium") is None or not Path(CHROMIUM).exists():
        pytest.skip("Debian's chromium is not installed")
    try:
        from playwright.sync_api import sync_playwright
    except ImportError:
        pytest.skip("playwright is not installed")
    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS)
        try:
            yield browser.new_page(viewport={"width": 1280, "height": 800})
        finally:
            browser.close()


def test_annotation_ui_end_to_end(annotation_dataset: Path, browser_page: Any, tmp_path: Path) -> None:
    page = browser_page
    proc, url = start_server(annotation_dataset, tmp_path / "server.log")
    try:
        _run(page, url, Api(url))
    finally:
        stop_server(proc)


def _run(page: Any, url: str, api: Api) -> None:
    origin = urlsplit(url)
    requests: list[str] = []
    errors: list[tuple[str, str]] = []  # (text, url) of console errors
    page.on("request", lambda r: requests.append(r.url))
    page.on("console", lambda m: errors.append((m.text, m.location.get("url", ""))) if m.type == "error" else None)
    page.on("pageerror", lambda e: errors.append((str(e), "")))

    info = api.get("/api/info")
    frames = api.get(f"/api/sessions/{SESSION}/{PARTICIPANT}/frames")
    assert frames["n"] == N_FRAMES
    t_ms: list[float] = frames["t_ms"]
    gx, gy = frames["gaze"]["x"], frames["gaze"]["y"]
    fixations: list[dict[str, int]] = frames["fixations"]

    # Start on a frame with gaze well inside the frame and far from the horizontal midline (so a
    # flipped y would miss), steady over the trail's frames (so the trail stays near it too).
    def steady(i: int) -> bool:
        trail = range(i - 8, i + 1)
        if any(gx[k] is None for k in trail):
            return False
        near = all(abs(gx[k] - gx[i]) < 0.05 and abs(gy[k] - gy[i]) < 0.05 for k in trail)
        return near and 0.1 < gx[i] < 0.9 and 0.1 < gy[i] < 0.9 and abs(gy[i] - 0.5) > 0.15

    p0 = next(i for i in range(300, 1000) if steady(i))
    page.goto(f"{url}#i={p0}")
    frame_loaded(page)
    assert pos(page) == p0
    assert page.evaluate("() => document.getElementById('frame').naturalWidth") == WIDTH
    assert page.input_value("#annotator") == "alice"
    assert page.text_content("#progress") == "0.0 %"

    # The gaze ring sits at (x, 1 - y) of the frame: bottom-left origin.
    assert page.evaluate(GAZE_PIXELS, [gx[p0], 1 - gy[p0]]) > 40
    assert page.evaluate(GAZE_PIXELS, [gx[p0], gy[p0]]) == 0

    # -- hold "3" (Face) for about a second of playback --------------------------------------
    page.keyboard.press("Space")
    wait_until(page, "(p) => Number(document.getElementById('position').dataset.pos) > p + 3", p0)
    before_down = pos(page)
    page.keyboard.down("3")
    after_down = pos(page)
    time.sleep(1.0)
    # While held: nothing sent yet, but the range shows (own line, palette).
    assert page.text_content("#saving") == "all saved"
    assert "Face" in page.text_content("#current li.own")
    assert page.get_attribute(".cue.held", "data-cue") == "face"
    before_up = pos(page)
    page.keyboard.up("3")
    after_up = pos(page)
    page.keyboard.press("Space")
    wait_saved(page, 1)
    held = api.labels()["layer"]["runs"]
    assert len(held) == 1, held
    assert held[0][2] == "face"
    a, b = held[0][0], held[0][1]
    assert before_down <= a <= after_down, (before_down, a, after_down)
    assert before_up <= b - 1 <= after_up, (before_up, b, after_up)
    assert 700 <= t_ms[b - 1] - t_ms[a] <= 1800, (a, b)

    # -- taps after stepping; erase; undo jumps back to what it changed; redo ---------------------
    q0 = pos(page)
    assert q0 >= b - 1
    for _ in range(3):
        page.keyboard.press("ArrowRight")
    q = q0 + 3
    wait_until(page, "(q) => document.getElementById('position').dataset.pos === String(q)", q)
    page.keyboard.press("5")
    page.keyboard.press("ArrowRight")
    page.keyboard.press("ArrowRight")
    page.keyboard.press("7")
    page.keyboard.press("ArrowRight")
    page.keyboard.press("1")  # r4: q+3 Cup
    page.keyboard.press("0")  # r5: q+3 erased
    page.keyboard.press("ArrowRight")
    page.keyboard.press("ArrowRight")
    page.keyboard.press("Control+z")  # r6: the erase undone, q+3 Cup again; the cursor goes there
    wait_saved(page, 6)
    assert pos(page) == q + 3
    with_cup = [[a, b, "face"], [q, q + 1, "other_cup"], [q + 2, q + 3, "final_position"], [q + 3, q + 4, "cup"]]
    assert api.labels()["layer"]["runs"] == with_cup
    page.keyboard.press("Control+z")  # r7: the Cup undone
    page.keyboard.press("Control+Shift+z")  # r8: redone
    page.keyboard.press("Control+z")  # r9: undone again
    wait_saved(page, 9)
    assert page.text_content("#status") == "undone r9"
    expected = with_cup[:3]
    assert api.labels()["layer"]["runs"] == expected

    # -- reload: everything saved is there, in the API and in the UI ------------------------------
    page.reload()
    frame_loaded(page)
    wait_saved(page, 9)
    assert pos(page) == q + 3, (pos(page), q, page.url)  # the URL kept the place
    layer = api.labels()["layer"]
    assert layer["runs"] == expected
    assert layer["can_redo"] is True
    labelled = (b - a) + 2
    assert layer["labelled"] == labelled
    assert page.text_content("#progress") == f"{100 * labelled / N_FRAMES:.1f} %"
    goto(page, q)
    assert "Other's Cup" in page.text_content("#current li.own")

    # The timeline is painted, with runs in cue colours.
    px = page.evaluate(TIMELINE_PIXELS, [c["color"] for c in info["cues"]])
    assert px["painted"] > 0.2 * px["total"], px
    assert len(px["hits"]) >= 3, px

    # -- timeline: click seeks (left to right), a drag pans without seeking, the wheel zooms --------
    goto(page, 0)
    box = page.locator("#timeline").bounding_box()
    y = box["y"] + box["height"] - 6

    def click_at(fraction: float) -> int:
        before = pos(page)
        page.mouse.click(box["x"] + fraction * box["width"], y)
        return int(wait_until(page, MOVED, before))

    left, right = click_at(0.3), click_at(0.7)
    assert 0 < left < right < N_FRAMES
    page.mouse.move(box["x"] + 0.5 * box["width"], y)
    page.mouse.down()
    page.mouse.move(box["x"] + 0.3 * box["width"], y, steps=5)
    page.mouse.up()
    assert pos(page) == right  # a drag is no click
    assert click_at(0.7) > right  # the drag panned the view towards later frames
    page.mouse.move(box["x"] + 0.5 * box["width"], y)
    for _ in range(4):
        page.mouse.wheel(0, -240)
    zoomed = click_at(0.7) - click_at(0.3)
    assert 0 < zoomed < right - left, (zoomed, right - left)

    # Hover names the cue under the pointer: find the auto row, check the run against the API.
    auto_runs = next(t for t in api.labels()["tracks"] if t["source"] == "auto")["runs"]
    names = {c["value"]: c["name"] for c in info["cues"]}
    tip = ""
    for k in range(int(box["height"])):
        page.mouse.move(box["x"] + 0.5 * box["width"], box["y"] + k)
        tip = page.evaluate("() => { const t = document.getElementById('tip'); return t.hidden ? '' : t.textContent; }")
        if tip.startswith("auto: "):
            break
    m = re.fullmatch(r"auto: (.+) · frames (\d+)–(\d+) \((\d+)\)", tip)
    assert m, tip
    start, last = int(m[2]), int(m[3])
    run = next(r for r in auto_runs if r[0] == start)
    assert run[1] == last + 1, (tip, run)
    assert names[run[2]] == m[1], (tip, run)

    # -- n: the next unlabelled frame after the held run -------------------------------------------
    goto(page, a)
    page.keyboard.press("n")
    wait_until(page, "(b) => document.getElementById('position').dataset.pos === String(b)", b)

    # -- Shift+digit: the whole fixation around the frame -----------------------------------------
    fix = next(f for f in fixations if f["start"] > q + 30 and f["stop"] - f["start"] >= 3)
    goto(page, (fix["start"] + fix["stop"]) // 2)
    page.keyboard.press("Shift+2")
    wait_saved(page, 10)
    expected.append([fix["start"], fix["stop"], "own_hand"])
    assert api.labels()["layer"]["runs"] == expected
    outside = next(i for i in range(fix["stop"], N_FRAMES) if not any(f["start"] <= i < f["stop"] for f in fixations))
    goto(page, outside)
    page.keyboard.press("Shift+2")
    wait_until(page, "(i) => document.getElementById('status').textContent === `no fixation at frame ${i}`", outside)

    # -- d: the next stretch where the own layer and auto disagree ---------------------------------
    auto = per_frame(next(t for t in api.labels()["tracks"] if t["source"] == "auto")["runs"])
    own = per_frame(expected)
    differs = [o is not None and u is not None and o != u for o, u in zip(own, auto, strict=True)]
    first = next((i for i in range(1, N_FRAMES) if differs[i] and not differs[i - 1]), None)
    goto(page, 0)
    page.keyboard.press("d")
    if first is None:
        wait_until(page, "() => document.getElementById('status').textContent === 'no disagreement with auto'")
    else:
        wait_until(page, "(i) => document.getElementById('position').dataset.pos === String(i)", first)

    # -- agreement panel: κ of alice vs auto, as the API computes it -------------------------------
    page.click("#agree-refresh")
    agreement = api.get(f"/api/sessions/{SESSION}/{PARTICIPANT}/agreement?a=alice&b=auto")
    assert agreement["n"] == sum(o is not None for o in own)
    kappa_text = "undefined" if agreement["kappa"] is None else f"{agreement['kappa']:.2f}"
    wait_until(
        page,
        "(k) => document.getElementById('agree-summary').textContent.startsWith(`κ ${k} ·`)",
        kappa_text,
    )
    assert page.locator("#confusion tbody tr").count() >= 2

    # -- another tab writes first: the UI's next edit gets 409, reloads, overwrites nothing ---------
    rev = api.labels()["layer"]["revision"]
    api.post("edits", {"annotator": "alice", "base_revision": rev, "start": 2000, "stop": 2010, "cue": "puzzle"})
    goto(page, 1990)
    page.keyboard.press("4")
    wait_until(page, "() => document.getElementById('status').textContent.startsWith('conflict: reloaded')")
    wait_saved(page, rev + 1)
    expected.append([2000, 2010, "puzzle"])
    assert api.labels()["layer"]["runs"] == expected
    assert page.text_content("#progress") == f"{100 * (labelled + fix['stop'] - fix['start'] + 10) / N_FRAMES:.1f} %"

    # -- a bad annotator name turns writing off ----------------------------------------------------
    page.fill("#annotator", "auto")
    page.keyboard.press("Enter")
    wait_until(page, "() => !document.getElementById('annotator-msg').hidden")
    page.keyboard.press("1")
    assert page.text_content("#status") == "set your annotator name to label"
    assert page.text_content("#saving") == "read only"
    assert api.labels()["layer"]["runs"] == expected

    # Chromium logs every 4xx response; the one 409 provoked above is the only error allowed.
    conflicts = [e for e in errors if "409" in e[0] and e[1].endswith("/edits")]
    assert len(conflicts) == 1, errors
    assert [e for e in errors if e not in conflicts] == []
    foreign = [r for r in requests if not r.startswith("data:") and urlsplit(r)[:2] != origin[:2]]
    assert not foreign, foreign
    assert any("/frames/" in r and r.endswith(".jpg") for r in requests)
