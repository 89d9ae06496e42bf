// gazelog annotate: review the automatic gaze-cue labels of a world video and label what they
// miss, frame by frame. The API, hotkeys and element ids are those of docs/annotation-tool.md.

import { renderAgreement } from "./agreement.js";
import { ApiError, getInfo, streamApi } from "./api.js";
import { drawGaze } from "./gaze.js";
import { HELP, actionOf, isTextEntry } from "./keys.js";
import { Layer, runsToCodes } from "./layer.js";
import { Clock, Preloader, RATES, nearestFrame } from "./player.js";
import { Timeline } from "./timeline.js";

const $ = (id) => document.getElementById(id);

const NAME_RE = /^[a-z0-9][a-z0-9_.-]{0,63}$/; // gazelog.annotate.store.SOURCE_NAME
const RESERVED = new Set(["auto", "truth"]);
const NAME_KEY = "gazelog.annotate.annotator";
const PLACE_KEY = "gazelog.annotate.place"; // sessionStorage: where this tab was, for a reload
const PRELOAD_AHEAD = 15; // images loaded ahead of the playing position
const AGREEMENT_DELAY_MS = 1200; // refresh the κ this long after the last saved edit
const HASH_DELAY_MS = 300;

const ui = {
  frame: $("frame"),
  gaze: $("gaze"),
  stage: $("stage"),
  viewer: $("viewer"),
  noimage: $("noimage"),
  annotator: $("annotator"),
  annotatorMsg: $("annotator-msg"),
  stream: $("stream"),
  status: $("status"),
  saving: $("saving"),
  progress: $("progress"),
  progressBar: $("progress-bar"),
  progressDetail: $("progress-detail"),
  position: $("position"),
  posI: $("pos-i"),
  posN: $("pos-n"),
  posFrame: $("pos-frame"),
  posTime: $("pos-time"),
  rate: $("rate"),
  play: $("play"),
  current: $("current"),
  palette: $("palette"),
  undo: $("undo"),
  redo: $("redo"),
  agreeA: $("agree-a"),
  agreeB: $("agree-b"),
  agreeSummary: $("agree-summary"),
  confusion: $("confusion"),
};

const app = {
  cues: [], // from /api/info, in GazeCue order; code k = cues[k - 1]
  codeOf: new Map(), // cue value → code
  api: null,
  streams: [], // every (session, participant) with a world video: {s, p, images}
  session: "",
  participant: "",
  frames: null, // the frames API answer
  n: 0,
  tMs: new Float64Array(1),
  fixations: [], // [[start, stop, null]]
  tracks: [], // label sources and other annotators: {source, kind, pending, runs, codes}
  layer: null, // the own Layer, null until a valid annotator name is set
  pos: 0,
  shownUrl: "",
  shownPos: 0, // the position whose image is on screen (playback may run ahead of slow images)
  imageWidth: 0, // the `w` asked of the server, 0 = full size
  hold: null, // a label key held now: {code, cue, start}
  clock: null,
  preloader: new Preloader(6),
};

// A click on the timeline seeks without scrolling the view under the pointer.
const timeline = new Timeline($("timeline"), $("tip"), (pos) => seek(pos, false));

// -- status lines ---------------------------------------------------------------------------
function setStatus(text, level = "info") {
  ui.status.textContent = text;
  ui.status.className = `status ${level}`;
}

function renderSaving() {
  const layer = app.layer;
  const [text, cls] = !layer
    ? ["read only", "off"]
    : layer.pending
      ? [`${layer.pending} unsaved…`, "busy"]
      : ["all saved", "ok"];
  ui.saving.textContent = text;
  ui.saving.className = `saving ${cls}`;
  ui.undo.disabled = !layer?.canUndo;
  ui.redo.disabled = !layer?.canRedo;
}

function renderProgress() {
  const state = app.layer?.state;
  if (!state) {
    ui.progress.textContent = "–";
    ui.progressBar.style.width = "0";
    ui.progressDetail.textContent = "set an annotator name to label";
    return;
  }
  const share = state.n ? state.labelled / state.n : 0;
  ui.progress.textContent = `${(100 * share).toFixed(1)} %`;
  ui.progressBar.style.width = `${100 * share}%`;
  ui.progressDetail.textContent = `${state.labelled} of ${state.n} frames labelled · revision ${state.revision}`;
}

// -- frame, gaze and position -----------------------------------------------------------------
function mmss(ms) {
  const total = Math.max(0, ms) / 1000;
  const m = Math.floor(total / 60);
  return `${String(m).padStart(2, "0")}:${(total - m * 60).toFixed(3).padStart(6, "0")}`;
}

function renderPosition() {
  const { pos, frames } = app;
  ui.position.dataset.pos = String(pos);
  ui.posI.textContent = String(pos);
  ui.posN.textContent = String(app.n);
  ui.posFrame.textContent = `frame #${frames.frame_index[pos]}`;
  ui.posTime.textContent = mmss(app.tMs[pos]);
}

function frameUrl(pos) {
  return app.api.frameUrl(pos, app.imageWidth);
}

// Ask the server for smaller images when the frame is shown much smaller than it is.
function fitStage() {
  if (!app.frames) return;
  const { width, height } = app.frames;
  const box = ui.viewer.getBoundingClientRect();
  const scale = Math.max(0.05, Math.min((box.width - 16) / width, (box.height - 16) / height));
  const w = Math.floor(width * scale);
  ui.stage.style.width = `${w}px`;
  ui.stage.style.height = `${Math.floor(height * scale)}px`;
  const need = w * (window.devicePixelRatio || 1);
  const imageWidth = need >= 0.75 * width ? 0 : Math.min(width, Math.ceil(need / 160) * 160);
  if (imageWidth !== app.imageWidth) {
    app.imageWidth = imageWidth;
    app.preloader.clear();
    app.shownUrl = "";
  }
  showFrame();
}

function showFrame() {
  if (!app.frames.images) {
    app.shownPos = app.pos;
  } else if (!app.clock.playing) {
    show(app.pos);
  } else {
    // The clock never waits for an image: show the newest one that has arrived, skipping the rest.
    const stride = playStride();
    for (let i = app.pos; i >= Math.max(0, app.pos - 3 * stride) && i !== app.shownPos; i--) {
      if (app.preloader.ready(frameUrl(i))) {
        show(i);
        break;
      }
    }
  }
  if (app.frames.images) prefetch();
  drawGaze(ui.gaze, app.frames.gaze, app.shownPos, fixationAt(app.shownPos) !== null);
}

function show(pos) {
  const url = frameUrl(pos);
  if (url !== app.shownUrl) ui.frame.src = url;
  app.shownUrl = url;
  app.shownPos = pos;
}

// Frames per display refresh (~60 Hz) while playing: at high rates only every few get shown.
function playStride() {
  const { n, tMs } = app;
  const fps = n > 1 ? (1000 * (n - 1)) / (tMs[n - 1] - tMs[0]) : 30;
  return Math.max(1, Math.floor((app.clock.rate * fps) / 60));
}

function prefetch() {
  const { pos, n, clock } = app;
  const urls = [];
  if (clock.playing) {
    const stride = playStride();
    for (let k = 1; k <= PRELOAD_AHEAD; k++) urls.push(pos + k * stride);
  } else {
    urls.push(pos + 1, pos - 1, pos + 2, pos + 3, pos - 2);
  }
  app.preloader.prefetch(urls.filter((i) => i >= 0 && i < n).map(frameUrl));
}

// -- labels -----------------------------------------------------------------------------------
function fixationAt(pos) {
  const f = app.fixations;
  let lo = 0;
  let hi = f.length - 1;
  while (lo <= hi) {
    const mid = (lo + hi) >> 1;
    if (pos < f[mid][0]) hi = mid - 1;
    else if (pos >= f[mid][1]) lo = mid + 1;
    else return f[mid];
  }
  return null;
}

function cueOfCode(code) {
  return code ? app.cues[code - 1] : null;
}

function cueByValue(value) {
  return value === null ? null : cueOfCode(app.codeOf.get(value));
}

/** The tracks drawn besides the own layer (the own committed source is the layer itself). */
function otherTracks() {
  return app.tracks.filter((t) => t.source !== app.layer?.annotator);
}

function refreshRows() {
  const rows = [{ label: "fixations", kind: "fixation", runs: app.fixations }];
  if (app.layer) rows.push({ label: `${app.layer.annotator} (you)`, kind: "own", runs: app.layer.state.runs });
  for (const t of otherTracks()) {
    rows.push({
      label: t.pending ? `${t.source}*` : t.source,
      kind: "source",
      runs: t.runs,
      title: t.pending ? "uncommitted edits" : "",
    });
  }
  timeline.setRows(rows);
  buildCurrent();
  buildAgreementChoices();
}

async function loadLabels() {
  const data = await app.api.labels(app.layer?.annotator);
  const tracks = data.tracks;
  // Asked without an annotator, the server answers with its default annotator's layer (see
  // NOTES): shown read-only, as one more track.
  if (!app.layer && data.layer && !tracks.some((t) => t.source === data.layer.annotator)) {
    const { annotator, runs, pending } = data.layer;
    tracks.push({ source: annotator, kind: "manual", runs, pending });
  }
  app.tracks = tracks.map((t) => ({ ...t, codes: runsToCodes(t.runs, app.n, app.codeOf) }));
  if (app.layer && data.layer) app.layer.reload(data.layer);
  refreshRows();
  renderLabels();
}

// The "this frame" list: one line per source, built when the sources change.
let currentLines = [];

function buildCurrent() {
  ui.current.replaceChildren();
  currentLines = [];
  const line = (name, cueAt, cls) => {
    const li = document.createElement("li");
    if (cls) li.className = cls;
    const src = document.createElement("span");
    src.className = "src";
    src.textContent = name;
    src.title = name;
    const chip = document.createElement("span");
    chip.className = "chip";
    const swatch = document.createElement("span");
    swatch.className = "swatch";
    const text = document.createElement("span");
    chip.append(swatch, text);
    li.append(src, chip);
    ui.current.append(li);
    currentLines.push({ cueAt, swatch, text });
  };
  // The own line shows a held key's cue before its range is sent.
  if (app.layer) {
    const ownCue = (i) => (app.hold ? cueByValue(app.hold.cue) : cueOfCode(app.layer.codes[i]));
    line(`${app.layer.annotator} (you)`, ownCue, "own");
  }
  for (const t of otherTracks()) line(t.source, (i) => cueOfCode(t.codes[i]));
  const li = document.createElement("li");
  const src = document.createElement("span");
  src.className = "src";
  src.textContent = "fixation";
  const text = document.createElement("span");
  text.className = "dim";
  li.append(src, text);
  ui.current.append(li);
  currentLines.push({ fixation: text });
}

function renderLabels() {
  const { pos } = app;
  for (const line of currentLines) {
    if (line.fixation) {
      const f = fixationAt(pos);
      line.fixation.textContent = f ? `frames ${f[0]}–${f[1] - 1} (${f[1] - f[0]})` : "none";
      continue;
    }
    const cue = line.cueAt(pos);
    line.text.textContent = cue ? cue.name : "—";
    line.swatch.classList.toggle("none", !cue);
    line.swatch.style.background = cue ? cue.color : "";
  }
  const own = app.layer ? cueOfCode(app.layer.codes[pos]) : null;
  for (const button of ui.palette.children) {
    button.classList.toggle("current", own?.value === button.dataset.cue);
    button.classList.toggle("held", app.hold !== null && app.hold.cue === button.dataset.cue);
    button.disabled = !app.layer;
  }
  timeline.pending = app.layer?.pendingEdits ?? [];
  timeline.invalidate();
  renderSaving();
  renderProgress();
}

function buildPalette() {
  ui.palette.replaceChildren();
  for (const cue of app.cues) {
    const b = document.createElement("button");
    b.type = "button";
    b.className = "cue";
    b.dataset.cue = cue.value;
    b.title = `${cue.name}: ${cue.hotkey} labels the frame, Shift+${cue.hotkey} the fixation`;
    const kbd = document.createElement("kbd");
    kbd.textContent = String(cue.hotkey);
    const swatch = document.createElement("span");
    swatch.className = "swatch";
    swatch.style.background = cue.color;
    const name = document.createElement("span");
    name.textContent = cue.name;
    b.append(kbd, swatch, name);
    b.addEventListener("click", (e) => {
      if (e.shiftKey) labelFixation(cue.value);
      else labelRange(app.pos, app.pos, cue.value);
    });
    ui.palette.append(b);
  }
}

function writer() {
  if (app.layer) return app.layer;
  setStatus("set your annotator name to label", "error");
  ui.annotatorMsg.hidden = false;
  return null;
}

/** Label the frames from `a` to `b`, both included, in either order. */
function labelRange(a, b, cue) {
  writer()?.edit(Math.min(a, b), Math.max(a, b) + 1, cue);
}

function labelFixation(cue) {
  if (!writer()) return;
  const f = fixationAt(app.pos);
  if (!f) {
    setStatus(`no fixation at frame ${app.pos}`, "warn");
    return;
  }
  app.layer.edit(f[0], f[1], cue);
}

function startHold(code, cue) {
  if (!writer()) return;
  if (app.hold) endHold();
  app.hold = { code, cue, start: app.pos };
  showHold();
  renderLabels();
}

function endHold() {
  const hold = app.hold;
  app.hold = null;
  timeline.hold = null;
  labelRange(hold.start, app.pos, hold.cue);
}

function showHold() {
  const { start, cue } = app.hold;
  timeline.hold = { start: Math.min(start, app.pos), stop: Math.max(start, app.pos) + 1, cue };
  timeline.invalidate();
}

function cueValue(digit) {
  return digit === 0 ? null : (app.cues[digit - 1]?.value ?? undefined);
}

// -- annotator ------------------------------------------------------------------------------
function annotatorProblem(name) {
  if (!name) return "enter your annotator name to start labelling";
  if (!NAME_RE.test(name)) return "1–64 lower-case letters, digits, _ . - (first a letter or digit)";
  if (RESERVED.has(name) || app.tracks.some((t) => t.source === name && t.kind !== "manual")) {
    return `“${name}” is a label source of the dataset, not an annotator`;
  }
  return null;
}

function refuseAnnotator(problem) {
  app.layer = null;
  ui.annotatorMsg.textContent = `${problem}; labelling is off`;
  ui.annotatorMsg.hidden = false;
  ui.annotator.classList.add("bad");
  refreshRows();
  renderLabels();
}

async function setAnnotator(raw) {
  const name = raw.trim();
  if (name === app.layer?.annotator) return;
  const problem = annotatorProblem(name);
  if (problem) {
    const had = app.layer !== null;
    refuseAnnotator(problem);
    if (had) await loadLabels(); // without the own layer, which then is one of the tracks
    return;
  }
  app.layer = newLayer(name);
  try {
    await loadLabels();
  } catch (err) {
    if (!(err instanceof ApiError) || err.status === 0) throw err;
    refuseAnnotator(err.message);
    await loadLabels();
    return;
  }
  localStorage.setItem(NAME_KEY, name);
  ui.annotatorMsg.hidden = true;
  ui.annotator.classList.remove("bad");
  scheduleAgreement(0);
}

function newLayer(name) {
  const layer = new Layer(app.api, name, app.n, app.codeOf);
  const mine = () => app.layer === layer;
  layer.addEventListener("change", () => {
    if (!mine()) return;
    const row = timeline.rows.find((r) => r.kind === "own");
    if (row) row.runs = layer.state.runs;
    renderLabels();
  });
  layer.addEventListener("status", (e) => {
    if (mine()) setStatus(e.detail.text, e.detail.level);
  });
  layer.addEventListener("saved", (e) => {
    if (!mine()) return;
    const { op, range } = e.detail;
    if (op.kind !== "edit" && range) seek(range[0]);
    scheduleAgreement();
  });
  layer.addEventListener("conflict", (e) => {
    if (!mine()) return;
    const { dropped } = e.detail;
    const lost = dropped > 1 ? ` (${dropped} unsaved changes dropped)` : dropped ? " (1 unsaved change dropped)" : "";
    // The layer sends nothing until it has the server's state again: retry until it does.
    const reload = () => {
      if (!mine()) return;
      loadLabels()
        .then(() => {
          setStatus(`conflict: reloaded${lost}`, "warn");
          scheduleAgreement();
        })
        .catch((err) => {
          fail(err);
          setTimeout(reload, 2000);
        });
    };
    reload();
  });
  return layer;
}

// -- navigation -------------------------------------------------------------------------------
function seek(pos, follow = true) {
  moveTo(Math.max(0, Math.min(app.n - 1, pos)), follow);
  app.clock.seek(app.pos);
}

function moveTo(pos, follow) {
  app.pos = pos;
  if (app.hold) showHold();
  timeline.setCursor(pos, follow);
  renderPosition();
  showFrame();
  renderLabels();
  scheduleHash();
}

function step(dir, second) {
  if (app.clock.playing) pause();
  let pos = app.pos + dir;
  if (second) {
    // By the frame table's times, not by rate × fps: frames may be missing.
    const target = nearestFrame(app.tMs, app.tMs[app.pos] + dir * 1000);
    if (target !== app.pos) pos = target;
  }
  seek(pos);
}

/**
 * The next (dir 1) or previous (-1) position where a stretch of frames matching `test` starts,
 * wrapping round the ends; null when no frame matches.
 */
function findStretch(test, dir) {
  const { n, pos } = app;
  for (let k = 1; k <= n; k++) {
    const i = (((pos + dir * k) % n) + n) % n;
    if (test(i) && (i === 0 || !test(i - 1))) return { i, wrapped: dir > 0 ? i <= pos : i >= pos };
  }
  return null;
}

function jumpNext(what, dir) {
  const layer = writer();
  if (!layer) return;
  let test;
  let none;
  if (what === "unlabelled") {
    test = (i) => layer.codes[i] === 0;
    none = "every frame is labelled";
  } else {
    const auto = app.tracks.find((t) => t.source === "auto");
    if (!auto) {
      setStatus("no auto labels to compare with", "warn");
      return;
    }
    test = (i) => layer.codes[i] !== 0 && auto.codes[i] !== 0 && layer.codes[i] !== auto.codes[i];
    none = "no disagreement with auto";
  }
  const hit = findStretch(test, dir);
  if (!hit) {
    setStatus(none, "warn");
    return;
  }
  if (app.clock.playing) pause();
  seek(hit.i);
  if (hit.wrapped) setStatus(`wrapped round to frame ${hit.i}`, "warn");
}

// -- playback ---------------------------------------------------------------------------------
function play() {
  app.clock.play(app.pos);
  renderPlay();
}

function pause() {
  app.clock.pause();
  renderPlay();
  showFrame(); // the exact frame, even if playback skipped its image
  scheduleHash();
}

function renderPlay() {
  const playing = app.clock.playing;
  ui.play.textContent = playing ? "❚❚" : "▶";
  ui.play.setAttribute("aria-pressed", String(playing));
  ui.play.setAttribute("aria-label", playing ? "pause" : "play");
}

function setRate(rate) {
  ui.rate.value = String(rate);
  app.clock.setRate(rate, app.pos);
}

// -- agreement --------------------------------------------------------------------------------
let agreementTimer = 0;
let agreementChosen = false; // once the user picks a or b, keep their choice

function scheduleAgreement(delay = AGREEMENT_DELAY_MS) {
  clearTimeout(agreementTimer);
  agreementTimer = setTimeout(refreshAgreement, delay);
}

function buildAgreementChoices() {
  const names = [];
  if (app.layer) names.push(app.layer.annotator);
  for (const t of otherTracks()) names.push(t.source);
  const fill = (select, preferred) => {
    const keep = agreementChosen && names.includes(select.value) ? select.value : preferred;
    select.replaceChildren(
      ...names.map((name) => {
        const o = document.createElement("option");
        o.value = o.textContent = name;
        return o;
      }),
    );
    select.value = keep;
  };
  const before = `${ui.agreeA.value}/${ui.agreeB.value}`;
  fill(ui.agreeA, app.layer?.annotator ?? names[0]);
  const a = ui.agreeA.value;
  fill(ui.agreeB, names.includes("auto") && a !== "auto" ? "auto" : names.find((n) => n !== a));
  if (`${ui.agreeA.value}/${ui.agreeB.value}` !== before) scheduleAgreement(0);
}

async function refreshAgreement() {
  const a = ui.agreeA.value;
  const b = ui.agreeB.value;
  if (!a || !b) return;
  const own = app.layer?.state;
  if (own && !own.revision && !own.labelled && [a, b].includes(app.layer.annotator)) {
    // The server knows a layer only after its first write (see NOTES).
    ui.agreeSummary.textContent = `nothing labelled by ${app.layer.annotator} yet`;
    ui.agreeSummary.dataset.kappa = "";
    ui.confusion.replaceChildren();
    return;
  }
  let r;
  try {
    r = await app.api.agreement(a, b);
  } catch (err) {
    ui.agreeSummary.textContent = `agreement: ${err.message}`;
    ui.confusion.replaceChildren();
    return;
  }
  if (a !== ui.agreeA.value || b !== ui.agreeB.value) return; // the choice changed meanwhile
  renderAgreement(ui.agreeSummary, ui.confusion, r, app.cues);
}

// -- the URL keeps the place: #s=session&p=participant&i=position ---------------------------
let hashTimer = 0;

function scheduleHash() {
  if (hashTimer) return;
  hashTimer = setTimeout(() => {
    hashTimer = 0;
    history.replaceState(null, "", `#${new URLSearchParams(place())}`);
  }, HASH_DELAY_MS);
}

function place() {
  return { s: app.session, p: app.participant, i: String(app.pos) };
}

function readHash() {
  const h = new URLSearchParams(location.hash.slice(1));
  const i = Number.parseInt(h.get("i") ?? "", 10);
  return { s: h.get("s"), p: h.get("p"), i: Number.isFinite(i) ? i : null };
}

// The URL lags the position by up to HASH_DELAY_MS; the place this tab left (reload) is exact.
function restoredPlace() {
  const h = readHash();
  try {
    const last = JSON.parse(sessionStorage.getItem(PLACE_KEY) ?? "null");
    if (last && (h.s ?? last.s) === last.s && (h.p ?? last.p) === last.p) return { ...last, i: Number(last.i) };
  } catch {
    // A damaged entry: the URL alone decides.
  }
  return h;
}

// -- keys -------------------------------------------------------------------------------------
function onKeyDown(e) {
  if (isTextEntry(e.target)) {
    if (e.key === "Escape") e.target.blur();
    return;
  }
  const action = actionOf(e);
  if (!action || !app.frames) return;
  e.preventDefault();
  switch (action.type) {
    case "label": {
      // A held key repeats; only the first press counts, the release ends the range.
      const cue = cueValue(action.cue);
      if (!e.repeat && cue !== undefined) startHold(e.code, cue);
      break;
    }
    case "fixation": {
      const cue = cueValue(action.cue);
      if (!e.repeat && cue !== undefined) labelFixation(cue);
      break;
    }
    case "step":
      step(action.dir, action.second);
      break;
    case "play":
      if (!e.repeat) (app.clock.playing ? pause : play)();
      break;
    case "rate": {
      const k = RATES.indexOf(app.clock.rate) + action.dir;
      setRate(RATES[Math.max(0, Math.min(RATES.length - 1, k))]);
      break;
    }
    case "next":
      jumpNext(action.what, action.dir);
      break;
    case "undo":
      writer()?.undo();
      break;
    case "redo":
      writer()?.redo();
      break;
  }
}

function onKeyUp(e) {
  if (app.hold && e.code === app.hold.code) endHold();
  // A focused button would take Space as a click on release; Space is play/pause here.
  if (e.code === "Space" && !isTextEntry(e.target)) e.preventDefault();
}

// -- start ------------------------------------------------------------------------------------
async function openStream(session, participant, pos) {
  if (app.clock?.playing) pause();
  app.session = session;
  app.participant = participant;
  ui.stream.value = String(app.streams.findIndex((x) => x.s === session && x.p === participant));
  app.api = streamApi(session, participant);
  const frames = await app.api.frames();
  app.frames = frames;
  app.n = frames.n;
  app.tMs = Float64Array.from(frames.t_ms);
  app.fixations = frames.fixations.map((f) => [f.start, f.stop, null]);
  app.clock = new Clock(
    app.tMs,
    (p) => {
      if (p !== app.pos) moveTo(p, true);
      else if (app.shownPos !== p) showFrame(); // its image may have arrived since
    },
    () => pause(),
  );
  app.clock.rate = Number(ui.rate.value);
  app.preloader.clear();
  app.shownUrl = "";
  app.pos = Math.max(0, Math.min(app.n - 1, pos ?? 0));
  app.layer = null;
  ui.frame.hidden = !frames.images;
  ui.noimage.hidden = frames.images;
  timeline.setFrames(app.tMs);
  await loadLabels(); // the sources first: a name clashing with one is refused
  await setAnnotator(ui.annotator.value);
  fitStage();
  seek(app.pos);
  renderPlay();
}

function wire() {
  window.addEventListener("keydown", onKeyDown);
  window.addEventListener("keyup", onKeyUp);
  // A key released while the window had no focus sends no keyup: end the range here.
  window.addEventListener("blur", () => {
    if (app.hold) endHold();
  });
  window.addEventListener("beforeunload", (e) => {
    if (app.layer?.pending) e.preventDefault(); // asks before unsaved edits are lost
  });
  window.addEventListener("pagehide", () => {
    if (app.frames) sessionStorage.setItem(PLACE_KEY, JSON.stringify(place()));
  });
  window.addEventListener("hashchange", () => {
    if (!app.frames) return; // still starting: the start reads the hash itself
    const h = readHash();
    const other = (h.s && h.s !== app.session) || (h.p && h.p !== app.participant);
    if (other) openStream(h.s ?? app.session, h.p ?? app.participant, h.i).catch(fail);
    else if (h.i !== null && h.i !== app.pos) seek(h.i);
  });
  new ResizeObserver(() => fitStage()).observe(ui.viewer);

  ui.annotator.addEventListener("change", () => setAnnotator(ui.annotator.value).catch(fail));
  ui.annotator.addEventListener("keydown", (e) => {
    if (e.key === "Enter") ui.annotator.blur();
  });
  ui.stream.addEventListener("change", () => {
    const { s, p } = app.streams[Number(ui.stream.value)];
    openStream(s, p, 0).catch(fail);
    ui.stream.blur();
  });
  ui.rate.addEventListener("change", () => {
    setRate(Number(ui.rate.value));
    ui.rate.blur();
  });
  ui.play.addEventListener("click", () => (app.clock.playing ? pause : play)());
  $("back").addEventListener("click", () => step(-1, false));
  $("forward").addEventListener("click", () => step(1, false));
  ui.undo.addEventListener("click", () => writer()?.undo());
  ui.redo.addEventListener("click", () => writer()?.redo());
  $("next-unlabelled").addEventListener("click", () => jumpNext("unlabelled", 1));
  $("next-disagreement").addEventListener("click", () => jumpNext("disagreement", 1));
  $("agree-refresh").addEventListener("click", () => refreshAgreement());
  for (const select of [ui.agreeA, ui.agreeB]) {
    select.addEventListener("change", () => {
      agreementChosen = true;
      scheduleAgreement(0);
    });
  }
}

function buildStatic() {
  for (const rate of RATES) {
    const o = document.createElement("option");
    o.value = String(rate);
    o.textContent = `${rate}×`;
    ui.rate.append(o);
  }
  ui.rate.value = "1";
  const help = $("help");
  for (const [keys, what] of HELP) {
    const tr = document.createElement("tr");
    const k = document.createElement("td");
    for (const [n, part] of keys.split(" ").entries()) {
      if (n) k.append(" ");
      if (["+", "/", "–"].includes(part)) k.append(part);
      else {
        const kbd = document.createElement("kbd");
        kbd.textContent = part;
        k.append(kbd);
      }
    }
    const d = document.createElement("td");
    d.textContent = what;
    tr.append(k, d);
    help.append(tr);
  }
}

function fail(err) {
  console.error(err); // unexpected: the e2e test fails on any console error
  setStatus(err instanceof ApiError ? err.message : String(err), "error");
}

async function boot() {
  buildStatic();
  wire();
  const info = await getInfo();
  app.cues = info.cues;
  app.codeOf = new Map(info.cues.map((c, k) => [c.value, k + 1]));
  timeline.setCues(info.cues);
  buildPalette();
  $("dataset").textContent = info.dataset;
  document.title = `${info.dataset} · gazelog annotate`;

  const streams = info.sessions.flatMap((s) => s.participants.map((p) => ({ s: s.id, p: p.id, images: p.images })));
  if (!streams.length) throw new Error("the dataset has no world video to annotate");
  app.streams = streams;
  ui.stream.replaceChildren(
    ...streams.map(({ s, p, images }, k) => {
      const o = document.createElement("option");
      o.value = String(k);
      o.textContent = `${s} · ${p}${images ? "" : " (no images)"}`;
      return o;
    }),
  );
  const h = restoredPlace();
  const chosen =
    streams.find((x) => x.s === h.s && x.p === h.p) ?? streams.find((x) => x.images) ?? streams[0];
  ui.annotator.value = info.annotator ?? localStorage.getItem(NAME_KEY) ?? "";
  await openStream(chosen.s, chosen.p, h.i);
  if (!app.layer) ui.annotator.focus();
}

boot().catch(fail);
