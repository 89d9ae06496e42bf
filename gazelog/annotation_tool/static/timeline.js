// The timeline canvas: an overview of the whole video, a time ruler, one row per label source
// (runs coloured by cue), the own layer (highlighted, with unsaved edits striped and a held
// key's range live), fixations and the cursor. Wheel zooms around the pointer, drag pans,
// click seeks, hover names what is under the pointer.

import { nearestFrame } from "./player.js";

const GUTTER = 112; // px left of the tracks, for the row names
const RIGHT = 8;
const OVERVIEW_Y = 4;
const OVERVIEW_H = 8;
const RULER_Y = 16;
const ROWS_Y = 38;
const ROW_H = 18;
const ROW_GAP = 4;
const MIN_SPAN = 12; // frames visible at the deepest zoom
const DEFAULT_SPAN_S = 60;
const DRAG_PX = 4; // a press that moves less than this is a click (seek), not a pan
const TICK_S = [0.1, 0.2, 0.5, 1, 2, 5, 10, 15, 30, 60, 120, 300, 600, 1800, 3600];

const COLOR = {
  bg: "#12151a",
  row: "#1b2028",
  own: "#1f3146",
  accent: "#4ea1ff",
  text: "#c9d1d9",
  dim: "#7d8590",
  grid: "rgba(255,255,255,0.07)",
  cursor: "#ffffff",
  fixation: ["#5b6573", "#8a94a3"],
  view: "rgba(78,161,255,0.9)",
};

/** m:ss(.f) of a time in ms. */
function clock(ms, decimals) {
  const s = ms / 1000;
  const m = Math.floor(s / 60);
  const rest = (s - m * 60).toFixed(decimals).padStart(decimals ? 3 + decimals : 2, "0");
  return `${m}:${rest}`;
}

/** The run of sorted, disjoint `runs` that contains `pos`, or undefined. */
function runAt(runs, pos) {
  let lo = 0;
  let hi = runs.length - 1;
  while (lo <= hi) {
    const mid = (lo + hi) >> 1;
    const [start, stop] = runs[mid];
    if (pos < start) hi = mid - 1;
    else if (pos >= stop) lo = mid + 1;
    else return runs[mid];
  }
  return undefined;
}

function stripes(color) {
  const c = document.createElement("canvas");
  c.width = c.height = 8;
  const g = c.getContext("2d");
  g.strokeStyle = color;
  g.lineWidth = 3;
  g.beginPath();
  g.moveTo(-2, 10);
  g.lineTo(10, -2);
  g.moveTo(6, 10);
  g.lineTo(10, 6);
  g.stroke();
  return c;
}

export class Timeline {
  #raf = 0;
  #drag = null;
  #stripes = null;

  /** `onSeek(pos)` when the user clicks a frame. */
  constructor(canvas, tip, onSeek) {
    this.canvas = canvas;
    this.ctx = canvas.getContext("2d");
    this.tip = tip;
    this.onSeek = onSeek;
    this.n = 1;
    this.tMs = [0];
    this.start = 0;
    this.span = 1;
    this.rows = [];
    this.colors = new Map(); // cue value → css colour
    this.names = new Map(); // cue value → display name
    this.cursor = 0;
    this.hold = null; // {start, stop, cue} of a key held now
    this.pending = []; // unacknowledged edits {start, stop, cue}
    new ResizeObserver(() => this.invalidate()).observe(canvas);
    canvas.addEventListener("wheel", (e) => this.#wheel(e), { passive: false });
    canvas.addEventListener("pointerdown", (e) => this.#down(e));
    canvas.addEventListener("pointermove", (e) => this.#move(e));
    canvas.addEventListener("pointerup", (e) => this.#up(e));
    canvas.addEventListener("pointercancel", () => {
      this.#drag = null;
    });
    canvas.addEventListener("pointerleave", () => {
      this.tip.hidden = true;
    });
  }

  setCues(cues) {
    this.colors = new Map(cues.map((c) => [c.value, c.color]));
    this.names = new Map(cues.map((c) => [c.value, c.name]));
  }

  setFrames(tMs) {
    this.tMs = tMs;
    this.n = tMs.length;
    const period = this.n > 1 ? (tMs[this.n - 1] - tMs[0]) / (this.n - 1) : 1000;
    this.span = Math.min(this.n, Math.max(MIN_SPAN, Math.round((DEFAULT_SPAN_S * 1000) / period)));
    this.start = 0;
    this.invalidate();
  }

  /** Rows top to bottom: {label, runs: [[start, stop, cue|null]], kind: "own"|"source"|"fixation", title}. */
  setRows(rows) {
    this.rows = rows;
    this.canvas.style.height = `${ROWS_Y + rows.length * (ROW_H + ROW_GAP) + 2}px`;
    this.invalidate();
  }

  /** Move the cursor; with `follow` (playback, stepping) keep it in view. */
  setCursor(pos, follow) {
    this.cursor = pos;
    if (follow && !this.#drag) {
      const rel = (pos - this.start) / this.span;
      if (rel > 0.92 || rel < 0) this.start = rel < 0 ? pos - 0.8 * this.span : pos - 0.1 * this.span;
      this.#clamp();
    }
    this.invalidate();
  }

  invalidate() {
    if (!this.#raf) this.#raf = requestAnimationFrame(() => this.draw());
  }

  get #trackW() {
    return Math.max(1, this.canvas.clientWidth - GUTTER - RIGHT);
  }

  #x(pos) {
    return GUTTER + ((pos - this.start) / this.span) * this.#trackW;
  }

  #pos(x) {
    return this.start + ((x - GUTTER) / this.#trackW) * this.span;
  }

  #clamp() {
    this.span = Math.min(this.n, Math.max(Math.min(MIN_SPAN, this.n), this.span));
    this.start = Math.min(this.n - this.span, Math.max(0, this.start));
  }

  draw() {
    this.#raf = 0;
    const { canvas, ctx } = this;
    const dpr = window.devicePixelRatio || 1;
    const w = canvas.clientWidth;
    const h = canvas.clientHeight;
    if (!w || !h) return;
    if (canvas.width !== Math.round(w * dpr) || canvas.height !== Math.round(h * dpr)) {
      canvas.width = Math.round(w * dpr);
      canvas.height = Math.round(h * dpr);
    }
    ctx.setTransform(dpr, 0, 0, dpr, 0, 0);
    ctx.fillStyle = COLOR.bg;
    ctx.fillRect(0, 0, w, h);
    this.#drawOverview();
    this.#drawRuler();
    this.rows.forEach((row, k) => this.#drawRow(row, ROWS_Y + k * (ROW_H + ROW_GAP), w));
    this.#drawCursor(h);
  }

  #drawOverview() {
    const { ctx, n } = this;
    const own = this.rows.find((r) => r.kind === "own");
    const x = (pos) => GUTTER + (pos / n) * this.#trackW;
    ctx.fillStyle = COLOR.row;
    ctx.fillRect(GUTTER, OVERVIEW_Y, this.#trackW, OVERVIEW_H);
    for (const [s, e, cue] of own?.runs ?? []) {
      ctx.fillStyle = this.colors.get(cue) ?? COLOR.dim;
      ctx.fillRect(x(s), OVERVIEW_Y, Math.max(1, x(e) - x(s)), OVERVIEW_H);
    }
    ctx.strokeStyle = COLOR.view;
    ctx.lineWidth = 1.5;
    const viewW = Math.max(2, x(this.start + this.span) - x(this.start));
    ctx.strokeRect(x(this.start), OVERVIEW_Y - 1, viewW, OVERVIEW_H + 2);
    ctx.fillStyle = COLOR.cursor;
    ctx.fillRect(x(this.cursor) - 0.5, OVERVIEW_Y - 2, 1.5, OVERVIEW_H + 4);
    ctx.fillStyle = COLOR.dim;
    ctx.font = "11px system-ui, sans-serif";
    ctx.textBaseline = "middle";
    ctx.fillText("whole video", 8, OVERVIEW_Y + OVERVIEW_H / 2);
  }

  #drawRuler() {
    const { ctx, tMs, n } = this;
    const msPerFrame = n > 1 ? (tMs[n - 1] - tMs[0]) / (n - 1) : 1000;
    const msPerPx = (this.span * msPerFrame) / this.#trackW;
    const step = TICK_S.find((s) => (s * 1000) / msPerPx >= 80) ?? TICK_S[TICK_S.length - 1];
    const decimals = step < 1 ? 1 : 0;
    const t0 = tMs[Math.max(0, Math.floor(this.start))];
    const t1 = tMs[Math.min(n - 1, Math.ceil(this.start + this.span))];
    ctx.font = "11px system-ui, sans-serif";
    ctx.textBaseline = "top";
    ctx.fillStyle = COLOR.dim;
    ctx.fillText(`${Math.round(this.span)} frames`, 8, RULER_Y + 3);
    ctx.save();
    ctx.beginPath();
    ctx.rect(GUTTER, 0, this.#trackW, this.canvas.clientHeight);
    ctx.clip();
    for (let t = Math.ceil(t0 / (step * 1000)) * step * 1000; t <= t1; t += step * 1000) {
      const x = Math.round(this.#x(nearestFrame(tMs, t))) + 0.5;
      ctx.fillStyle = COLOR.grid;
      ctx.fillRect(x, RULER_Y + 12, 1, this.canvas.clientHeight);
      ctx.fillStyle = COLOR.dim;
      ctx.fillText(clock(t, decimals), x + 3, RULER_Y + 1);
    }
    // Frame boundaries once a frame is wide enough to aim at.
    const pxPerFrame = this.#trackW / this.span;
    if (pxPerFrame >= 6) {
      ctx.fillStyle = COLOR.grid;
      for (let i = Math.floor(this.start); i <= this.start + this.span; i++) {
        ctx.fillRect(Math.round(this.#x(i)), ROWS_Y - 2, 1, this.canvas.clientHeight);
      }
    }
    ctx.restore();
  }

  #drawRow(row, y, w) {
    const { ctx } = this;
    const own = row.kind === "own";
    ctx.fillStyle = own ? COLOR.own : COLOR.row;
    ctx.fillRect(0, y - 2, w, ROW_H + 4 - ROW_GAP / 2);
    if (own) {
      ctx.fillStyle = COLOR.accent;
      ctx.fillRect(0, y - 2, 3, ROW_H + 4 - ROW_GAP / 2);
    }
    ctx.fillStyle = own ? "#ffffff" : COLOR.text;
    ctx.font = `${own ? "600 " : ""}12px system-ui, sans-serif`;
    ctx.textBaseline = "middle";
    const label = row.label.length > 15 ? `${row.label.slice(0, 14)}…` : row.label;
    ctx.fillText(label, 10, y + ROW_H / 2);

    ctx.save();
    ctx.beginPath();
    ctx.rect(GUTTER, y - 2, this.#trackW, ROW_H + 4);
    ctx.clip();
    const lo = this.start;
    const hi = this.start + this.span;
    let k = 0;
    for (const [s, e, cue] of row.runs) {
      k += 1;
      if (e <= lo || s >= hi) continue;
      ctx.fillStyle = row.kind === "fixation" ? COLOR.fixation[k % 2] : this.colors.get(cue) ?? COLOR.dim;
      this.#bar(s, e, y, row.kind === "fixation" ? 1 : 0);
    }
    if (own) this.#drawUnsaved(y);
    ctx.restore();
  }

  // Fill frames [s, e) of a row; at least one pixel wide so single frames stay visible.
  #bar(s, e, y, inset) {
    const x0 = Math.round(this.#x(s));
    const x1 = Math.round(this.#x(e));
    this.ctx.fillRect(x0 + (x1 - x0 > 3 ? inset : 0), y, Math.max(1, x1 - x0 - (x1 - x0 > 3 ? inset : 0)), ROW_H);
  }

  #drawUnsaved(y) {
    const { ctx } = this;
    this.#stripes ??= ctx.createPattern(stripes("rgba(255,255,255,0.55)"), "repeat");
    for (const { start, stop, cue } of this.pending) {
      ctx.fillStyle = cue === null ? COLOR.own : this.colors.get(cue) ?? COLOR.dim;
      this.#bar(start, stop, y, 0);
      ctx.fillStyle = this.#stripes;
      this.#bar(start, stop, y, 0);
    }
    if (this.hold) {
      const { start, stop, cue } = this.hold;
      ctx.fillStyle = cue === null ? COLOR.own : this.colors.get(cue) ?? COLOR.dim;
      this.#bar(start, stop, y, 0);
      ctx.strokeStyle = "#ffffff";
      ctx.lineWidth = 2;
      ctx.strokeRect(Math.round(this.#x(start)) + 1, y + 1, Math.max(1, this.#x(stop) - this.#x(start) - 2), ROW_H - 2);
    }
  }

  #drawCursor(h) {
    const { ctx } = this;
    if (this.cursor + 1 < this.start || this.cursor > this.start + this.span) return;
    const x0 = this.#x(this.cursor);
    const x1 = this.#x(this.cursor + 1);
    ctx.save();
    ctx.beginPath();
    ctx.rect(GUTTER, 0, this.#trackW, h);
    ctx.clip();
    ctx.fillStyle = "rgba(255,255,255,0.16)";
    ctx.fillRect(x0, RULER_Y + 12, Math.max(1, x1 - x0), h);
    ctx.fillStyle = COLOR.cursor;
    ctx.fillRect(Math.round((x0 + x1) / 2) - 1, RULER_Y + 12, 2, h);
    ctx.beginPath();
    ctx.moveTo((x0 + x1) / 2 - 5, RULER_Y + 12);
    ctx.lineTo((x0 + x1) / 2 + 5, RULER_Y + 12);
    ctx.lineTo((x0 + x1) / 2, RULER_Y + 18);
    ctx.fill();
    ctx.restore();
  }

  #rowAt(y) {
    const k = Math.floor((y - ROWS_Y + ROW_GAP / 2) / (ROW_H + ROW_GAP));
    return k >= 0 && k < this.rows.length ? this.rows[k] : undefined;
  }

  #wheel(e) {
    e.preventDefault();
    const unit = e.deltaMode === 1 ? 16 : e.deltaMode === 2 ? this.#trackW : 1;
    const dx = e.deltaX * unit;
    const dy = e.deltaY * unit;
    if (e.shiftKey || Math.abs(dx) > Math.abs(dy)) {
      this.start += ((e.shiftKey ? dy : dx) / this.#trackW) * this.span;
    } else {
      const x = Math.max(GUTTER, e.offsetX);
      const anchor = this.#pos(x);
      this.span *= Math.exp(dy * 0.0025);
      this.#clamp();
      this.start = anchor - ((x - GUTTER) / this.#trackW) * this.span;
    }
    this.#clamp();
    this.invalidate();
  }

  #down(e) {
    if (e.button !== 0) return;
    if (e.offsetY < RULER_Y && e.offsetX >= GUTTER) {
      // The overview: jump there.
      const pos = Math.floor(((e.offsetX - GUTTER) / this.#trackW) * this.n);
      this.start = pos - this.span / 2;
      this.#clamp();
      this.onSeek(Math.min(this.n - 1, Math.max(0, pos)));
      return;
    }
    this.#drag = { x: e.offsetX, start: this.start, moved: false };
    this.canvas.setPointerCapture(e.pointerId);
  }

  #move(e) {
    if (this.#drag) {
      const dx = e.offsetX - this.#drag.x;
      if (Math.abs(dx) >= DRAG_PX) this.#drag.moved = true;
      if (this.#drag.moved) {
        this.start = this.#drag.start - (dx / this.#trackW) * this.span;
        this.#clamp();
        this.invalidate();
        this.tip.hidden = true;
        return;
      }
    }
    this.#hover(e);
  }

  #up(e) {
    const drag = this.#drag;
    this.#drag = null;
    if (drag && !drag.moved && e.offsetX >= GUTTER) {
      this.onSeek(Math.min(this.n - 1, Math.max(0, Math.floor(this.#pos(e.offsetX)))));
    }
  }

  #hover(e) {
    const row = this.#rowAt(e.offsetY);
    if (!row || e.offsetX < GUTTER) {
      this.tip.hidden = true;
      return;
    }
    const pos = Math.floor(this.#pos(e.offsetX));
    if (pos < 0 || pos >= this.n) {
      this.tip.hidden = true;
      return;
    }
    const run = runAt(row.runs, pos);
    const frames = run && `frames ${run[0]}–${run[1] - 1} (${run[1] - run[0]})`;
    let text;
    if (row.kind === "fixation") {
      text = run ? `fixation · ${frames}` : `no fixation · frame ${pos}`;
    } else if (run) {
      text = `${row.label}: ${this.names.get(run[2]) ?? run[2]} · ${frames}`;
    } else {
      text = `${row.label}: unlabelled · frame ${pos}`;
    }
    if (row.title) text += ` · ${row.title}`;
    this.tip.textContent = text;
    this.tip.hidden = false;
    const left = Math.min(e.offsetX + 14, this.canvas.clientWidth - this.tip.offsetWidth - 4);
    this.tip.style.left = `${Math.max(0, left)}px`;
    this.tip.style.top = `${e.offsetY + 16}px`;
  }
}
