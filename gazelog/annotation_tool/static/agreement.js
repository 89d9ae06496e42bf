// The agreement panel's result: κ, raw agreement, frames compared and the confusion matrix
// (rows a, columns b) of the agreement API's answer.

/** Fill `s` (the summary line) and `table` from `r`; `cues` name the cue values. */
export function renderAgreement(s, table, r, cues) {
  s.replaceChildren();
  const bold = (text) => {
    const el = document.createElement("b");
    el.textContent = text;
    return el;
  };
  s.dataset.kappa = r.kappa === null ? "" : String(r.kappa);
  if (!r.n) {
    s.textContent = `no frame labelled by both ${r.a} and ${r.b} (${r.excluded} excluded)`;
    table.replaceChildren();
    return;
  }
  const kappa = r.kappa === null ? "undefined" : r.kappa.toFixed(2);
  s.append(
    "κ ",
    bold(kappa),
    ` · raw agreement ${(100 * r.agreement).toFixed(1)} % · ${r.n} frames compared (${r.excluded} excluded)`,
  );

  // Rows a, columns b; cues neither side used are left out.
  const names = new Map(cues.map((c) => [c.value, c.name]));
  const used = r.cues.map((_, k) => r.confusion[k].some((v) => v) || r.confusion.some((row) => row[k]));
  const idx = r.cues.map((_, k) => k).filter((k) => used[k]);
  const max = Math.max(1, ...idx.flatMap((i) => idx.map((j) => r.confusion[i][j])));
  const cell = (tag, text, title) => {
    const el = document.createElement(tag);
    el.textContent = text;
    if (title) el.title = title;
    return el;
  };
  const head = document.createElement("thead");
  const hr = document.createElement("tr");
  hr.append(cell("th", `${r.a} ↓ / ${r.b} →`));
  for (const j of idx) hr.append(cell("th", names.get(r.cues[j]) ?? r.cues[j]));
  head.append(hr);
  const body = document.createElement("tbody");
  for (const i of idx) {
    const tr = document.createElement("tr");
    tr.append(cell("th", names.get(r.cues[i]) ?? r.cues[i]));
    for (const j of idx) {
      const v = r.confusion[i][j];
      const td = cell("td", String(v), `${r.a}: ${names.get(r.cues[i])}, ${r.b}: ${names.get(r.cues[j])}`);
      if (i === j) td.className = "diag";
      if (v) td.style.background = `rgba(${i === j ? "63, 185, 80" : "248, 81, 73"}, ${0.15 + (0.6 * v) / max})`;
      tr.append(td);
    }
    body.append(tr);
  }
  table.replaceChildren(head, body);
}
