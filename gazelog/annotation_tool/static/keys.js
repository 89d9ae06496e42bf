// The hotkeys of docs/annotation-tool.md as actions. Digits come from `code` (the physical key)
// so that Shift+3 is still 3 on every keyboard layout; letters and brackets from `key` (what
// the key types), so `[` works where it sits behind AltGr.

/** Whether the key went to a field the user types into (the hotkeys then stay out of the way). */
export function isTextEntry(target) {
  if (!(target instanceof HTMLElement)) return false;
  if (target.isContentEditable) return true;
  if (target instanceof HTMLInputElement) return !["checkbox", "radio", "button", "submit"].includes(target.type);
  return target instanceof HTMLTextAreaElement || target instanceof HTMLSelectElement;
}

/** The digit 0-9 of a digit key (top row or keypad), else null. */
function digitOf(e) {
  const m = /^(?:Digit|Numpad)(\d)$/.exec(e.code);
  return m ? Number(m[1]) : null;
}

/**
 * The action of a keydown, or null. `{type: "label", cue}` (cue 1-9, 0 erases) labels the
 * current frame or, held, a range; `{type: "fixation", cue}` the fixation around it.
 */
export function actionOf(e) {
  if (e.altKey) return null;
  if (e.ctrlKey || e.metaKey) {
    if (e.code === "KeyZ") return { type: e.shiftKey ? "redo" : "undo" };
    if (e.code === "KeyY" && !e.shiftKey) return { type: "redo" };
    return null;
  }
  const digit = digitOf(e);
  if (digit !== null) return { type: e.shiftKey ? "fixation" : "label", cue: digit };
  if (e.code === "Delete") return { type: e.shiftKey ? "fixation" : "label", cue: 0 };
  if (e.code === "Space") return { type: "play" };
  switch (e.key) {
    case "ArrowLeft":
      return { type: "step", dir: -1, second: e.shiftKey };
    case "ArrowRight":
      return { type: "step", dir: 1, second: e.shiftKey };
    case "[":
      return { type: "rate", dir: -1 };
    case "]":
      return { type: "rate", dir: 1 };
    case "n":
    case "N":
      return { type: "next", what: "unlabelled", dir: e.shiftKey ? -1 : 1 };
    case "d":
    case "D":
      return { type: "next", what: "disagreement", dir: e.shiftKey ? -1 : 1 };
    default:
      return null;
  }
}

/** The hotkey table shown in the help panel: [keys, what]. */
export const HELP = [
  ["1 – 9", "label the frame; hold while playing: every frame until release"],
  ["Shift + 1 – 9", "label the whole fixation around the frame"],
  ["0 / Del", "erase (held: the range; with Shift: the fixation)"],
  ["← / →", "one frame back / forward"],
  ["Shift + ← / →", "one second back / forward"],
  ["Space", "play / pause"],
  ["[ / ]", "slower / faster (0.25 – 4×)"],
  ["n / Shift + n", "next / previous unlabelled frame"],
  ["d / Shift + d", "next / previous disagreement with auto"],
  ["Ctrl + Z", "undo"],
  ["Ctrl + Shift + Z / Ctrl + Y", "redo"],
];
