"""Procedural textures of the handover study's room, for :mod:`gazelog.simulate.render`.

Every texture is a BGR ``uint8`` image drawn from one :class:`numpy.random.Generator`, so one
seed gives one room. Walls carry posters, shelves with books, a door, a window, a whiteboard,
a pinboard and a clock over a plaster noise; the floor is parquet, carpet tiles or speckled
vinyl; the ceiling has suspended tiles with light panels; the table top is wood with tape
rings at the cup places. Every surface has fine texture, so that optical flow finds features
wherever the camera looks.
"""

from __future__ import annotations

import cv2
import numpy as np
import numpy.typing as npt

from gazelog.simulate import scene as S

Image = npt.NDArray[np.uint8]
F32 = npt.NDArray[np.float32]
Colour = tuple[int, int, int]

#: Texel sizes (metres per texel), about one output pixel at the usual viewing distances.
ROOM_TEXEL_M = 0.008
TABLE_TEXEL_M = 0.0025
PLATE_TEXEL_M = 0.001
#: LEGO stud spacing.
STUD_PITCH_M = 0.008

PAINTS: tuple[Colour, ...] = ((200, 214, 222), (214, 212, 200), (190, 205, 200), (218, 220, 221), (180, 200, 220))


def noise(rng: np.random.Generator, h: int, w: int, cell_px: float, *, aspect: float = 1.0) -> F32:
    """Smooth noise of about unit standard deviation with features ``cell_px`` (x ``aspect`` along x) apart."""
    gh = max(2, int(h / cell_px) + 2)
    gw = max(2, int(w / (cell_px * aspect)) + 2)
    g = rng.standard_normal((gh, gw)).astype(np.float32)
    return np.asarray(cv2.resize(g, (w, h), interpolation=cv2.INTER_CUBIC), dtype=np.float32)


def fbm(rng: np.random.Generator, h: int, w: int, cell_px: float, *, octaves: int = 3, aspect: float = 1.0) -> F32:
    out = np.zeros((h, w), np.float32)
    amp = 1.0
    for _ in range(octaves):
        out += amp * noise(rng, h, w, max(cell_px, 1.0), aspect=aspect)
        cell_px /= 2.0
        amp *= 0.6
    return out


def add_luma(img: Image, delta: F32) -> Image:
    """``img`` plus a grey-level field (saturated)."""
    out: Image = np.clip(img.astype(np.float32) + delta[:, :, None], 0, 255).astype(np.uint8)
    return out


def _colour(rng: np.random.Generator, lo: int = 30, hi: int = 230) -> Colour:
    c = rng.integers(lo, hi, 3)
    return (int(c[0]), int(c[1]), int(c[2]))


def _jitter(c: Colour, rng: np.random.Generator, amount: int) -> Colour:
    d = rng.integers(-amount, amount + 1, 3)
    return (int(np.clip(c[0] + d[0], 0, 255)), int(np.clip(c[1] + d[1], 0, 255)), int(np.clip(c[2] + d[2], 0, 255)))


def _text_lines(img: Image, rng: np.random.Generator, box: tuple[int, int, int, int], ink: Colour) -> None:
    """Rows of word-like bars in ``box`` (x0, y0, x1, y1)."""
    x0, y0, x1, y1 = box
    line_h = max(2, int(rng.integers(4, 9)))
    y = y0
    while y + line_h < y1:
        x = x0
        while x < x1:
            wd = int(rng.integers(line_h, 5 * line_h))
            if x + wd > x1:
                break
            cv2.rectangle(img, (x, y), (x + wd, y + line_h - 2), ink, -1)
            x += wd + max(2, line_h // 2)
        y += line_h + int(rng.integers(2, 5))


def poster(rng: np.random.Generator, h: int, w: int) -> Image:
    img = np.empty((h, w, 3), np.uint8)
    img[:] = _colour(rng, 40, 250)
    m = max(2, min(h, w) // 14)
    kind = int(rng.integers(0, 3))
    if kind == 0:  # abstract art
        for _ in range(int(rng.integers(6, 16))):
            c = _colour(rng)
            cx, cy = int(rng.integers(0, w)), int(rng.integers(0, h))
            r = int(rng.integers(max(2, w // 12), max(3, w // 3)))
            if rng.random() < 0.5:
                cv2.circle(img, (cx, cy), r, c, -1, cv2.LINE_AA)
            else:
                cv2.rectangle(img, (cx - r, cy - r // 2), (cx + r, cy + r), c, -1)
        for _ in range(int(rng.integers(3, 8))):
            p = rng.integers(0, [w, h, w, h])
            cv2.line(img, (int(p[0]), int(p[1])), (int(p[2]), int(p[3])), _colour(rng), int(rng.integers(1, 4)))
    else:  # a scientific poster or a chart
        img[:] = _jitter((235, 235, 235), rng, 15)
        cv2.rectangle(img, (0, 0), (w, h // 7), _colour(rng, 20, 160), -1)
        _text_lines(img, rng, (m, m, w - m, h // 7 - m), (245, 245, 245))
        cols = int(rng.integers(1, 4))
        cw = (w - m) // cols
        for k in range(cols):
            xa, xb = m + k * cw, (k + 1) * cw
            ya = h // 7 + m
            if kind == 2 or rng.random() < 0.5:  # a figure
                fb = ya + (h - ya) // 3
                cv2.rectangle(img, (xa, ya), (xb - m, fb), (255, 255, 255), -1)
                pts = np.stack([np.linspace(xa + 2, xb - m - 2, 12), rng.uniform(ya + 2, fb - 2, 12)], 1)
                cv2.polylines(img, [pts.astype(np.int32)], False, _colour(rng, 0, 200), 2, cv2.LINE_AA)
                ya = fb + m
            _text_lines(img, rng, (xa, ya, xb - m, h - m), (40, 40, 40))
    cv2.rectangle(img, (0, 0), (w - 1, h - 1), (250, 250, 250), max(1, m // 2))
    return img


def shelf(rng: np.random.Generator, h: int, w: int) -> Image:
    wood = _jitter((60, 95, 140), rng, 30)
    img = np.empty((h, w, 3), np.uint8)
    img[:] = (wood[0] // 2, wood[1] // 2, wood[2] // 2)
    t = max(2, h // 60)
    n_boards = int(rng.integers(4, 6))
    ys = np.linspace(t, h - t, n_boards + 1).astype(int)
    for k in range(n_boards):
        top, bottom = ys[k] + t, ys[k + 1]
        x = t
        while x < w - t:
            bw = int(rng.integers(3, 9))
            if rng.random() < 0.12:  # a gap or a box
                bw = int(rng.integers(8, 30))
                if rng.random() < 0.5:
                    bh = int((bottom - top) * rng.uniform(0.3, 0.7))
                    cv2.rectangle(img, (x, bottom - bh), (min(x + bw, w - t), bottom), _colour(rng, 60, 200), -1)
            else:
                bh = int((bottom - top) * rng.uniform(0.6, 0.95))
                c = _colour(rng, 20, 220)
                cv2.rectangle(img, (x, bottom - bh), (min(x + bw, w - t), bottom), c, -1)
                cv2.line(img, (x, bottom - bh // 2), (min(x + bw, w - t), bottom - bh // 2), (230, 230, 230), 1)
            x += bw + 1
        cv2.rectangle(img, (0, bottom), (w, bottom + t), wood, -1)
    cv2.rectangle(img, (0, 0), (w - 1, h - 1), wood, t)
    return img


def door(rng: np.random.Generator, h: int, w: int) -> Image:
    base = _jitter((70, 110, 150), rng, 25)
    img = add_luma(np.full((h, w, 3), base, np.uint8), 10 * noise(rng, h, w, 40.0, aspect=0.15))
    f = max(2, w // 14)
    cv2.rectangle(img, (0, 0), (w - 1, h - 1), (235, 235, 235), f)
    for y0, y1 in ((0.08, 0.45), (0.55, 0.92)):
        cv2.rectangle(
            img, (3 * f, int(y0 * h)), (w - 3 * f, int(y1 * h)), (base[0] - 25, base[1] - 25, base[2] - 25), 2
        )
    cv2.circle(img, (w - 3 * f, int(0.5 * h)), max(2, f), (180, 180, 185), -1, cv2.LINE_AA)
    return img


def window(rng: np.random.Generator, h: int, w: int) -> Image:
    yy = np.linspace(0, 1, h, dtype=np.float32)[:, None]
    sky = np.stack([235 - 30 * yy, 215 - 20 * yy, 170 + 20 * yy], axis=2) * np.ones((1, w, 1), np.float32)
    trees = noise(rng, h, w, 12.0) + 3.0 * (yy - 0.55)
    green = np.array([60, 120, 70], np.float32) + 25 * noise(rng, h, w, 4.0)[:, :, None]
    img = np.where((trees > 0.6)[:, :, None], green, sky)
    img = np.clip(img + 6 * noise(rng, h, w, 3.0)[:, :, None], 0, 255).astype(np.uint8)
    f = max(2, w // 25)
    frame = (240, 240, 240)
    cv2.rectangle(img, (0, 0), (w - 1, h - 1), frame, 2 * f)
    cv2.line(img, (w // 2, 0), (w // 2, h), frame, f)
    cv2.line(img, (0, h // 2), (w, h // 2), frame, f)
    return img


def whiteboard(rng: np.random.Generator, h: int, w: int) -> Image:
    img = add_luma(np.full((h, w, 3), (238, 240, 240), np.uint8), 3 * noise(rng, h, w, 20.0))
    for _ in range(int(rng.integers(5, 12))):
        n = int(rng.integers(4, 12))
        c = ((160, 60, 30), (40, 40, 200), (40, 40, 40))[int(rng.integers(0, 3))]
        start = rng.uniform([0.05 * w, 0.05 * h], [0.8 * w, 0.85 * h])
        pts = start + np.cumsum(rng.normal(0, 0.05 * w, (n, 2)), axis=0)
        cv2.polylines(img, [pts.astype(np.int32)], False, c, 2, cv2.LINE_AA)
    cv2.rectangle(img, (0, 0), (w - 1, h - 1), (190, 190, 195), max(2, w // 60))
    return img


def pinboard(rng: np.random.Generator, h: int, w: int) -> Image:
    cork = np.array([95, 140, 185], np.float32) + 25 * noise(rng, h, w, 1.5)[:, :, None]
    img: Image = np.clip(cork, 0, 255).astype(np.uint8)
    for _ in range(int(rng.integers(6, 14))):
        s = int(rng.integers(max(4, w // 10), max(5, w // 4)))
        cx, cy = float(rng.uniform(s, w - s)), float(rng.uniform(s, h - s))
        box = cv2.boxPoints(((cx, cy), (float(s), float(s * rng.uniform(0.7, 1.4))), float(rng.uniform(-15, 15))))
        cv2.fillConvexPoly(img, box.astype(np.int32), _colour(rng, 150, 255), cv2.LINE_AA)
        text = (int(cx - s / 3), int(cy - s / 3), int(cx + s / 3), int(cy + s / 3))
        _text_lines(img, rng, text, (60, 60, 60))
        cv2.circle(img, (int(cx), int(cy - s / 2.5)), 2, _colour(rng), -1)
    cv2.rectangle(img, (0, 0), (w - 1, h - 1), (60, 80, 110), max(2, w // 50))
    return img


def clock(img: Image, rng: np.random.Generator, cx: int, cy: int, r: int) -> None:
    cv2.circle(img, (cx, cy), r, (245, 245, 245), -1, cv2.LINE_AA)
    cv2.circle(img, (cx, cy), r, (30, 30, 30), max(1, r // 10), cv2.LINE_AA)
    for k in range(12):
        a = k * np.pi / 6
        p0 = (int(cx + 0.75 * r * np.cos(a)), int(cy + 0.75 * r * np.sin(a)))
        p1 = (int(cx + 0.9 * r * np.cos(a)), int(cy + 0.9 * r * np.sin(a)))
        cv2.line(img, p0, p1, (30, 30, 30), 1, cv2.LINE_AA)
    for length, a in ((0.5, rng.uniform(0, 2 * np.pi)), (0.8, rng.uniform(0, 2 * np.pi))):
        cv2.line(img, (cx, cy), (int(cx + length * r * np.cos(a)), int(cy + length * r * np.sin(a))), (20, 20, 20), 2)


def wall(rng: np.random.Generator, width_m: float, height_m: float, texel_m: float = ROOM_TEXEL_M) -> Image:
    """A wall seen from inside the room: row 0 at the ceiling, column 0 at the left end."""
    w, h = round(width_m / texel_m), round(height_m / texel_m)
    paint = _jitter(PAINTS[int(rng.integers(0, len(PAINTS)))], rng, 10)
    img = np.empty((h, w, 3), np.uint8)
    img[:] = paint
    px = 1.0 / texel_m

    def v(z_m: float) -> int:  # row of a height above the floor
        return round((height_m - z_m) * px)

    if rng.random() < 0.5:  # a painted band
        z = float(rng.uniform(0.8, 1.1))
        cv2.rectangle(img, (0, v(z)), (w, h), _jitter(paint, rng, 40), -1)
        cv2.line(img, (0, v(z)), (w, v(z)), (240, 240, 240), max(2, round(0.03 * px)))
    kinds = ("poster", "poster", "shelf", "door", "window", "whiteboard", "pinboard", "poster")
    x = round(float(rng.uniform(0.15, 0.5)) * px)
    used_door = False
    while True:
        kind = kinds[int(rng.integers(0, len(kinds)))]
        if kind == "door":
            if used_door:
                kind = "poster"
            used_door = True
        size = {
            "poster": (rng.uniform(0.4, 0.8), rng.uniform(0.55, 1.0), rng.uniform(1.3, 1.8)),
            "shelf": (rng.uniform(0.7, 1.4), rng.uniform(1.6, 2.1), 0.0),
            "door": (0.9, 2.05, 0.0),
            "window": (rng.uniform(1.0, 1.6), 1.3, 0.9),
            "whiteboard": (rng.uniform(1.0, 1.8), 1.0, 0.95),
            "pinboard": (rng.uniform(0.6, 1.1), 0.8, 1.1),
        }[kind]
        iw, ih, z0 = round(float(size[0]) * px), round(float(size[1]) * px), float(size[2])
        if x + iw > w - round(0.15 * px):
            break
        y1 = v(z0)
        y0 = max(0, y1 - ih)
        draw = {"poster": poster, "shelf": shelf, "door": door, "window": window}
        draw |= {"whiteboard": whiteboard, "pinboard": pinboard}
        img[y0:y1, x : x + iw] = draw[kind](rng, y1 - y0, iw)
        if kind == "window":  # a radiator under it
            rx0, rx1, ry0, ry1 = x + iw // 6, x + 5 * iw // 6, v(0.75), v(0.15)
            img[ry0:ry1, rx0:rx1] = (225, 228, 230)
            for xx in range(rx0, rx1, max(2, round(0.04 * px))):
                cv2.line(img, (xx, ry0), (xx, ry1), (170, 172, 175), 1)
        x += iw + round(float(rng.uniform(0.15, 0.6)) * px)
        if rng.random() < 0.25 and x + round(0.4 * px) < w:  # a clock or a socket in the gap
            clock(img, rng, x - round(0.12 * px), v(2.2), round(0.12 * px))
    # Skirting board, plaster and fine noise everywhere.
    cv2.rectangle(img, (0, v(0.1)), (w, h), _jitter((200, 200, 200), rng, 50), -1)
    cv2.line(img, (0, v(0.1)), (w, v(0.1)), (90, 90, 90), 1)
    luma = 7.0 * fbm(rng, h, w, 6.0, octaves=3) + 3.0 * rng.standard_normal((h, w)).astype(np.float32)
    luma += np.linspace(8, -8, h, dtype=np.float32)[:, None]  # lighter near the ceiling lights
    return add_luma(img, luma)


def floor(rng: np.random.Generator, w: int, h: int) -> Image:
    kind = int(rng.integers(0, 3))
    if kind == 0:  # parquet: planks along x
        base = np.array(_jitter((70, 115, 160), rng, 20), np.float32)
        img = np.empty((h, w, 3), np.float32)
        pw = int(rng.integers(16, 24))
        for r0 in range(0, h, pw):
            x = -int(rng.integers(0, 200))
            while x < w:
                length = int(rng.integers(100, 220))
                tone = base * rng.uniform(0.8, 1.15)
                img[r0 : r0 + pw, max(0, x) : max(0, x + length)] = tone
                x += length
        img += 12 * fbm(rng, h, w, 8.0, octaves=2, aspect=8.0)[:, :, None]
        out = np.clip(img, 0, 255).astype(np.uint8)
        for r0 in range(0, h, pw):
            cv2.line(out, (0, r0), (w, r0), (40, 60, 80), 1)
    elif kind == 1:  # carpet tiles, 0.5 m
        carpet = _jitter((110, 105, 100), rng, 30)
        out = np.empty((h, w, 3), np.uint8)
        t = 62
        for r0 in range(0, h, t):
            for c0 in range(0, w, t):
                out[r0 : r0 + t, c0 : c0 + t] = _jitter(carpet, rng, 12)
        out = add_luma(out, 14 * rng.standard_normal((h, w)).astype(np.float32) + 6 * noise(rng, h, w, 3.0))
    else:  # speckled vinyl with a tile grid
        out = np.full((h, w, 3), _jitter((175, 180, 185), rng, 25), np.uint8)
        speck = rng.random((h, w)) < 0.06
        out[speck] = _jitter((60, 60, 70), rng, 20)
        out = add_luma(out, 8 * noise(rng, h, w, 10.0) + 4 * rng.standard_normal((h, w)).astype(np.float32))
        for k in range(0, max(w, h), 38):
            cv2.line(out, (k, 0), (k, h), (120, 125, 130), 1)
            cv2.line(out, (0, k), (w, k), (120, 125, 130), 1)
    return out


def ceiling(rng: np.random.Generator, w: int, h: int) -> Image:
    """Suspended tiles of 0.6 m with a T-bar grid and light panels."""
    out = np.full((h, w, 3), _jitter((222, 224, 226), rng, 8), np.uint8)
    holes = rng.random((h, w)) < 0.08
    out[holes] = (150, 150, 155)
    out = add_luma(out, 6 * noise(rng, h, w, 6.0) + 3 * rng.standard_normal((h, w)).astype(np.float32))
    t = round(0.6 / ROOM_TEXEL_M)
    for r0 in range(0, h, t):
        for c0 in range(0, w, t):
            if rng.random() < 0.18:
                cv2.rectangle(out, (c0 + 3, r0 + 3), (c0 + t - 3, r0 + t - 3), (252, 252, 250), -1)
                for k in range(c0 + 6, c0 + t - 3, 6):
                    cv2.line(out, (k, r0 + 3), (k, r0 + t - 3), (205, 205, 205), 1)
            elif rng.random() < 0.05:
                cv2.rectangle(out, (c0 + 20, r0 + 20), (c0 + t - 20, r0 + t - 20), (120, 120, 125), -1)
                for k in range(r0 + 22, r0 + t - 20, 4):
                    cv2.line(out, (c0 + 22, k), (c0 + t - 22, k), (200, 200, 200), 1)
    for k in range(0, max(w, h), t):
        cv2.line(out, (k, 0), (k, h), (175, 175, 180), 2)
        cv2.line(out, (0, k), (w, k), (175, 175, 180), 2)
    return out


def table_top(rng: np.random.Generator, texel_m: float = TABLE_TEXEL_M) -> Image:
    """The table top: columns along world +y from ``-TABLE_HALF_WIDTH_M``, rows along +x from ``-TABLE_HALF_DEPTH_M``;
    light wood grain, tape rings at every cup place and a tape line down the middle."""
    w, h = round(2 * S.TABLE_HALF_WIDTH_M / texel_m), round(2 * S.TABLE_HALF_DEPTH_M / texel_m)
    base = np.array(_jitter((120, 170, 205), rng, 15), np.float32)
    grain = 14 * fbm(rng, h, w, 10.0, octaves=3, aspect=10.0) + 9 * noise(rng, h, w, 2.5, aspect=5.0)
    grain += 7 * noise(rng, h, w, 6.0, aspect=1.5)  # blotches: texture along the grain too
    img = np.clip(base[None, None, :] + grain[:, :, None] * np.array([0.7, 0.9, 1.0], np.float32), 0, 255)
    out = add_luma(img.astype(np.uint8), 3.0 * rng.standard_normal((h, w)).astype(np.float32))

    def px(p: npt.NDArray[np.float64]) -> tuple[int, int]:
        return (round((p[1] + S.TABLE_HALF_WIDTH_M) / texel_m), round((p[0] + S.TABLE_HALF_DEPTH_M) / texel_m))

    tape = (40, 40, 40)
    r = round((S.CUP_RADIUS_M + 0.012) / texel_m)
    for side in S.SIDES:
        for kind in ("start", "final"):
            for k in range(3):
                cv2.circle(out, px(side.slot(kind, k)), r, tape, 3, cv2.LINE_AA)
    cv2.line(out, (0, h // 2), (w, h // 2), (60, 140, 200), 4)
    cv2.rectangle(out, (0, 0), (w - 1, h - 1), (60, 90, 120), 4)
    return out


def baseplate(
    colour: Colour, size_m: float, stud_pitch_m: float = STUD_PITCH_M, texel_m: float = PLATE_TEXEL_M
) -> Image:
    """A LEGO baseplate: flat colour with a grid of studs."""
    n = round(size_m / texel_m)
    out = np.full((n, n, 3), colour, np.uint8)
    step = stud_pitch_m / texel_m
    light = tuple(min(255, c + 35) for c in colour)
    dark = tuple(max(0, c - 45) for c in colour)
    for i in range(int(n / step)):
        for j in range(int(n / step)):
            c = (round((i + 0.5) * step), round((j + 0.5) * step))
            cv2.circle(out, c, round(0.3 * step), dark, -1, cv2.LINE_AA)
            cv2.circle(out, (c[0] - 1, c[1] - 1), round(0.25 * step), light, -1, cv2.LINE_AA)
    return out


def room(rng: np.random.Generator) -> dict[str, Image]:
    """The six room surfaces: ``wall_xp`` (at ``x = +ROOM_HALF_DEPTH_M``), ``wall_xn``, ``wall_yp``, ``wall_yn``,
    ``floor`` and ``ceiling`` (those two with columns along +x and rows along +y)."""
    dw, dh = 2 * S.ROOM_HALF_WIDTH_M, 2 * S.ROOM_HALF_DEPTH_M
    out = {
        "wall_xp": wall(rng, dw, S.ROOM_HEIGHT_M),
        "wall_xn": wall(rng, dw, S.ROOM_HEIGHT_M),
        "wall_yp": wall(rng, dh, S.ROOM_HEIGHT_M),
        "wall_yn": wall(rng, dh, S.ROOM_HEIGHT_M),
    }
    w, h = round(dh / ROOM_TEXEL_M), round(dw / ROOM_TEXEL_M)
    out["floor"] = floor(rng, w, h)
    out["ceiling"] = ceiling(rng, w, h)
    return out
