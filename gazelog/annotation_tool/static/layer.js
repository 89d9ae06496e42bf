// The annotator's own layer: the server's state (runs, revision) plus the writes it has not
// acknowledged yet. Writes go out one at a time, in order, each against the revision the
// previous answer gave, so a tab never overwrites what another tab wrote in between (409).

import { ApiError } from "./api.js";

/** Per-frame cue codes (0 = unlabelled, k = the k-th cue) of half-open `[start, stop, cue]` runs. */
export function runsToCodes(runs, n, codeOf) {
  const codes = new Uint8Array(n);
  for (const [start, stop, cue] of runs) {
    codes.fill(codeOf.get(cue) ?? 0, Math.max(0, start), Math.min(n, stop));
  }
  return codes;
}

const MAX_RETRY_MS = 8000;

/**
 * Events: `change` (what to display changed), `saved` ({op, revision, range}), `status`
 * ({text, level}), `conflict` ({dropped}: the server has a newer revision; the owner refetches
 * and calls `reload`).
 */
export class Layer extends EventTarget {
  #queue = []; // writes not acknowledged, in order; the first may be in flight
  #sending = false;
  #blocked = false; // after a conflict, until `reload` brings the server's state
  #retryMs = 0;

  constructor(api, annotator, n, codeOf) {
    super();
    this.api = api;
    this.annotator = annotator;
    this.n = n;
    this.codeOf = codeOf;
    this.#apply({ annotator, revision: 0, runs: [], can_undo: false, can_redo: false, labelled: 0, n });
  }

  /** The server's state of the layer (from the labels API), e.g. after a conflict. */
  reload(layer) {
    this.#blocked = false;
    this.#apply(layer);
    this.#pump();
  }

  get revision() {
    return this.state.revision;
  }

  get pending() {
    return this.#queue.length;
  }

  /** Edits not acknowledged yet (drawn as unsaved on the timeline). */
  get pendingEdits() {
    return this.#queue.filter((op) => op.kind === "edit");
  }

  get canUndo() {
    return this.state.can_undo || this.#queue.some((op) => op.kind === "edit");
  }

  get canRedo() {
    return this.state.can_redo || this.#queue.some((op) => op.kind === "undo");
  }

  /** Set `[start, stop)` to `cue` (a cue value, or null to erase). */
  edit(start, stop, cue) {
    this.#queue.push({ kind: "edit", start, stop, cue, code: cue === null ? 0 : this.codeOf.get(cue) });
    this.#refresh();
    this.#pump();
  }

  undo() {
    this.#queue.push({ kind: "undo" });
    this.#refresh();
    this.#pump();
  }

  redo() {
    this.#queue.push({ kind: "redo" });
    this.#refresh();
    this.#pump();
  }

  #apply(layer) {
    this.state = layer;
    this.saved = runsToCodes(layer.runs, this.n, this.codeOf);
    this.#refresh();
  }

  // What to show: the saved codes with the unacknowledged edits laid over them in order.
  #refresh() {
    this.codes = this.saved.slice();
    for (const op of this.#queue) if (op.kind === "edit") this.codes.fill(op.code, op.start, op.stop);
    this.dispatchEvent(new Event("change"));
  }

  #status(text, level = "info") {
    this.dispatchEvent(new CustomEvent("status", { detail: { text, level } }));
  }

  async #pump() {
    if (this.#sending || this.#blocked) return;
    this.#sending = true;
    try {
      while (this.#queue.length && !this.#blocked) await this.#sendFirst();
    } finally {
      this.#sending = false;
    }
  }

  async #sendFirst() {
    const op = this.#queue[0];
    const base = this.state.revision;
    const body = { annotator: this.annotator, base_revision: base };
    let res;
    try {
      if (op.kind === "edit") res = await this.api.edit({ ...body, start: op.start, stop: op.stop, cue: op.cue });
      else res = await this.api[op.kind](body);
    } catch (err) {
      if (!(err instanceof ApiError)) throw err;
      await this.#failed(op, base, err);
      return;
    }
    this.#retryMs = 0;
    this.#queue.shift();
    this.#apply({ ...res.layer, revision: res.revision });
    const verb = op.kind === "edit" ? "saved" : op.kind === "undo" ? "undone" : "redone";
    this.#status(`${verb} r${res.revision}`);
    this.dispatchEvent(new CustomEvent("saved", { detail: { op, revision: res.revision, range: res.range } }));
  }

  async #failed(op, base, err) {
    if (err.status === 0) {
      // The server is down or restarting: keep every edit and try again, slower each time.
      this.#retryMs = Math.min(MAX_RETRY_MS, this.#retryMs ? this.#retryMs * 2 : 500);
      this.#status(`server unreachable, retrying (${this.#queue.length} unsaved)`, "error");
      await new Promise((resolve) => setTimeout(resolve, this.#retryMs));
      return;
    }
    if (err.status === 409 && op.kind !== "edit" && err.body.revision === base) {
      // Our revision is current: the 409 means there is nothing to undo/redo.
      this.#queue.shift();
      this.#refresh();
      this.#status(`nothing to ${op.kind}`, "warn");
      return;
    }
    if (err.status === 409) {
      // Another tab wrote first. Drop our queue rather than replay it over their work.
      const dropped = this.#queue.length;
      this.#queue = [];
      this.#blocked = true;
      this.#refresh();
      this.dispatchEvent(new CustomEvent("conflict", { detail: { dropped, revision: err.body.revision } }));
      return;
    }
    this.#queue.shift();
    this.#refresh();
    this.#status(`${op.kind} refused (${err.status}): ${err.message}`, "error");
  }
}
