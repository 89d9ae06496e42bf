// The HTTP API of `gazelog annotate` (docs/annotation-tool.md). Same origin only: every URL is
// a path, so the browser never talks to another host.

/** A failed request: `status` is the HTTP status (0 when the server could not be reached). */
export class ApiError extends Error {
  constructor(status, body) {
    super(body?.error ?? (status ? `HTTP ${status}` : "server unreachable"));
    this.status = status;
    this.body = body ?? {};
  }
}

async function request(method, url, body) {
  const init = { method, headers: { Accept: "application/json" } };
  if (body !== undefined) {
    init.headers["Content-Type"] = "application/json";
    init.body = JSON.stringify(body);
  }
  let res;
  try {
    res = await fetch(url, init);
  } catch {
    throw new ApiError(0, null);
  }
  let data = null;
  try {
    data = await res.json();
  } catch {
    // A non-JSON body (a proxy error page, say) still fails below by its status.
  }
  if (!res.ok) throw new ApiError(res.status, data);
  return data;
}

export const getInfo = () => request("GET", "/api/info");

/** The routes of one participant's world video in one session. */
export function streamApi(session, participant) {
  const base = `/api/sessions/${encodeURIComponent(session)}/${encodeURIComponent(participant)}`;
  return {
    frames: () => request("GET", `${base}/frames`),
    labels: (annotator) =>
      request("GET", annotator ? `${base}/labels?annotator=${encodeURIComponent(annotator)}` : `${base}/labels`),
    edit: (body) => request("POST", `${base}/edits`, body),
    undo: (body) => request("POST", `${base}/undo`, body),
    redo: (body) => request("POST", `${base}/redo`, body),
    agreement: (a, b) =>
      request("GET", `${base}/agreement?a=${encodeURIComponent(a)}&b=${encodeURIComponent(b)}`),
    frameUrl: (i, w) => `${base}/frames/${i}.jpg${w ? `?w=${w}` : ""}`,
  };
}
