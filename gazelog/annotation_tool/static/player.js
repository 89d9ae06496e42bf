// Frame-accurate playback. The position follows the wall clock × rate through the frame table's
// own times (t_ms), so dropped or irregular camera frames play at their real times (no
// time × fps arithmetic), and a slow image never holds the clock back: frames are skipped.

export const RATES = [0.25, 0.5, 1, 2, 4];

/** The last position whose time is ≤ t (0 when t is before the first frame). */
function frameAt(tMs, t) {
  let lo = 0;
  let hi = tMs.length - 1;
  while (lo < hi) {
    const mid = (lo + hi + 1) >> 1;
    if (tMs[mid] <= t) lo = mid;
    else hi = mid - 1;
  }
  return lo;
}

/** The position whose time is nearest to t. */
export function nearestFrame(tMs, t) {
  const i = frameAt(tMs, t);
  return i + 1 < tMs.length && tMs[i + 1] - t < t - tMs[i] ? i + 1 : i;
}

export class Clock {
  #t0 = 0; // media time (ms) at wall time #wall0
  #wall0 = 0;
  #raf = 0;

  /** `onFrame(pos)` runs on every animation frame while playing; `onEnd()` at the last frame. */
  constructor(tMs, onFrame, onEnd) {
    this.tMs = tMs;
    this.onFrame = onFrame;
    this.onEnd = onEnd;
    this.playing = false;
    this.rate = 1;
  }

  play(pos) {
    this.#rebase(pos >= this.tMs.length - 1 ? 0 : pos);
    this.playing = true;
    cancelAnimationFrame(this.#raf);
    this.#raf = requestAnimationFrame((now) => this.#tick(now));
  }

  pause() {
    this.playing = false;
    cancelAnimationFrame(this.#raf);
  }

  /** Continue from `pos` (a seek while playing). */
  seek(pos) {
    if (this.playing) this.#rebase(pos);
  }

  setRate(rate, pos) {
    this.rate = rate;
    if (this.playing) this.#rebase(pos);
  }

  #rebase(pos) {
    this.#t0 = this.tMs[pos];
    this.#wall0 = performance.now();
  }

  #tick(now) {
    if (!this.playing) return;
    // The first callback's timestamp can precede play(); never step back before the start.
    const t = this.#t0 + Math.max(0, now - this.#wall0) * this.rate;
    const last = this.tMs.length - 1;
    const pos = frameAt(this.tMs, t);
    this.onFrame(pos);
    if (pos >= last) {
      this.pause();
      this.onEnd();
      return;
    }
    this.#raf = requestAnimationFrame((n) => this.#tick(n));
  }
}

/** Loads frame images ahead of need, a few at a time, keeping the most recent ones. */
export class Preloader {
  #images = new Map(); // url → Image, oldest first
  #loading = 0;

  constructor(parallel = 4, keep = 90) {
    this.parallel = parallel;
    this.keep = keep;
  }

  ready(url) {
    const img = this.#images.get(url);
    return img !== undefined && img.complete && img.naturalWidth > 0;
  }

  /** Start loading the first of `urls` that are neither loaded nor loading. */
  prefetch(urls) {
    for (const url of urls) {
      if (this.#loading >= this.parallel) return;
      if (this.#images.has(url)) continue;
      const img = new Image();
      this.#loading += 1;
      const done = () => {
        this.#loading -= 1;
      };
      img.addEventListener("load", done, { once: true });
      img.addEventListener("error", done, { once: true });
      img.decoding = "async";
      img.src = url;
      this.#images.set(url, img);
    }
    while (this.#images.size > this.keep) this.#images.delete(this.#images.keys().next().value);
  }

  clear() {
    this.#images.clear();
  }
}
