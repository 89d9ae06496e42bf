"""The annotation tool's HTTP API (Starlette), the security guard in front of it, and the UI's
static files. ``docs/annotation-tool.md`` is the contract.

Blocking work (SQLite, Parquet, MCAP reads, OpenCV) runs in sync endpoints, which Starlette
runs in its thread pool; the POST endpoints read their (small, bounded) body on the event
loop and hand the rest to the pool.
"""

from __future__ import annotations

import json
import re
from collections.abc import Awaitable, Callable, Iterable, MutableMapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from starlette.applications import Starlette
from starlette.concurrency import run_in_threadpool
from starlette.datastructures import Headers, MutableHeaders
from starlette.exceptions import HTTPException
from starlette.requests import Request
from starlette.responses import FileResponse, Response
from starlette.routing import Mount, Route
from starlette.staticfiles import StaticFiles

from gazelog import __version__
from gazelog.annotate.agreement import agreement
from gazelog.annotate.store import LabelKind
from gazelog.annotation_tool.codes import CUES, CodeArray, empty_codes, runs_json, values
from gazelog.annotation_tool.frames import FrameImages
from gazelog.annotation_tool.journal import Change, Journal, LayerKey, LayerView
from gazelog.annotation_tool.tracks import DatasetIndex, check_annotator
from gazelog.cues import CUE_VALUES, GazeCue
from gazelog.errors import ConflictError, GazelogError, InvalidDataError, NotFoundError, UsageError

STATIC_DIR = Path(__file__).parent / "static"
#: Largest accepted request body (an edit is ~100 bytes).
MAX_BODY = 16 * 1024
#: No inline script or style, nothing from elsewhere, never framed.
CSP = (
    "default-src 'self'; img-src 'self' data: blob:; object-src 'none'; base-uri 'none'; "
    "frame-ancestors 'none'; form-action 'self'"
)
_KIND_ORDER = {LabelKind.AUTO: 0, LabelKind.TRUTH: 1, LabelKind.IMPORTED: 2, LabelKind.MANUAL: 3}
_FRAME_NAME = re.compile(r"^(0|[1-9][0-9]{0,9})\.jpg$")
_WIDTH = re.compile(r"^[1-9][0-9]{0,4}$")


class ApiError(Exception):
    """An HTTP error with a JSON body ``{"error": message, **fields}``."""

    def __init__(self, status: int, message: str, **fields: Any) -> None:
        super().__init__(message)
        self.status = status
        self.message = message
        self.fields = fields


def json_response(data: Any, status: int = 200, headers: dict[str, str] | None = None) -> Response:
    body = json.dumps(data, separators=(",", ":"), allow_nan=False).encode()
    return Response(body, status_code=status, media_type="application/json", headers=headers)


def _error(status: int, message: str, **fields: Any) -> Response:
    return json_response({"error": message, **fields}, status)


@dataclass
class ToolContext:
    """Everything the endpoints share; owned by :mod:`gazelog.annotation_tool.serve`."""

    index: DatasetIndex
    journal: Journal
    images: FrameImages
    #: The default annotator (``--annotator``), or ``None``.
    annotator: str | None


# -- security -------------------------------------------------------------------------------
Scope = MutableMapping[str, Any]
Message = MutableMapping[str, Any]
Receive = Callable[[], Awaitable[Message]]
Send = Callable[[Message], Awaitable[None]]
ASGIApp = Callable[[Scope, Receive, Send], Awaitable[None]]


def own_hosts(host: str, port: int) -> frozenset[str]:
    """The ``Host`` headers a browser sends for this server: its own host:port and the loopback
    names (a DNS-rebinding page sends its own name and is refused)."""
    names = {host.lower(), "localhost", "127.0.0.1", "[::1]"}
    names = {f"[{n}]" if ":" in n and not n.startswith("[") else n for n in names}
    out = {f"{n}:{port}" for n in names}
    if port == 80:
        out |= names
    return frozenset(out)


class Guard:
    """Pure ASGI middleware in front of everything (no request reaches a route unchecked).

    * ``Host`` must be one of :func:`own_hosts` (else 400): DNS rebinding.
    * Only GET, HEAD and POST (else 405). A POST needs ``Content-Type: application/json``
      (415), an ``Origin`` that is this server's (403: cross-site requests, which a browser
      sends with the user's access to localhost) and a ``Content-Length`` of at most
      :data:`MAX_BODY` (413; the endpoints count the streamed bytes too).
    * Every response gets ``X-Content-Type-Options: nosniff``, the strict
      ``Content-Security-Policy``, ``Referrer-Policy: no-referrer`` and
      ``Cross-Origin-Resource-Policy: same-origin``.
    """

    def __init__(self, app: ASGIApp, *, hosts: Iterable[str]) -> None:
        self.app = app
        self.hosts = frozenset(h.lower() for h in hosts)
        self.origins = frozenset(f"http://{h}" for h in self.hosts)

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        headers = Headers(scope=scope)

        async def secured(message: Message) -> None:
            if message["type"] == "http.response.start":
                h = MutableHeaders(scope=message)
                h["X-Content-Type-Options"] = "nosniff"
                h["Content-Security-Policy"] = CSP
                h["Referrer-Policy"] = "no-referrer"
                h["Cross-Origin-Resource-Policy"] = "same-origin"
            await send(message)

        refusal = self._refusal(scope["method"], headers)
        if refusal is not None:
            await refusal(scope, receive, secured)
            return
        await self.app(scope, receive, secured)

    def _refusal(self, method: str, headers: Headers) -> Response | None:
        host = headers.get("host", "").lower()
        if host not in self.hosts:
            return _error(400, f"unexpected Host header {host!r}; open the URL the server printed")
        if method in ("GET", "HEAD"):
            return None
        if method != "POST":
            return _error(405, f"method {method} not allowed")
        ctype = headers.get("content-type", "").split(";", 1)[0].strip().lower()
        if ctype != "application/json":
            return _error(415, "a write needs Content-Type: application/json")
        origin = headers.get("origin", "").lower()
        if origin not in self.origins:
            return _error(403, f"a write needs this server's Origin, not {origin or 'none'!r}")
        length = headers.get("content-length")
        if length is not None:
            if not length.isdigit():
                return _error(400, "bad Content-Length")
            if int(length) > MAX_BODY:
                return _error(413, f"request body over {MAX_BODY} bytes", limit=MAX_BODY)
        return None


# -- JSON views -------------------------------------------------------------------------------
def layer_json(view: LayerView) -> dict[str, Any]:
    return {
        "annotator": view.key.annotator,
        "revision": view.revision,
        "runs": runs_json(view.codes),
        "can_undo": view.can_undo,
        "can_redo": view.can_redo,
        "labelled": view.labelled,
        "n": view.n,
        "pending": view.pending,
        "committed_revision": view.committed_revision,
    }


def _floats(a: np.ndarray[Any, Any], digits: int) -> list[float | None]:
    r = np.round(a, digits)
    return [None if not np.isfinite(v) else float(v) for v in r.tolist()]


def _int(body: dict[str, Any], name: str) -> int:
    v = body.get(name)
    if not isinstance(v, int) or isinstance(v, bool):
        raise ApiError(422, f"{name!r} must be an integer", field=name)
    return v


class Api:
    """The endpoints (bound methods; the sync ones run in Starlette's thread pool)."""

    def __init__(self, ctx: ToolContext) -> None:
        self.ctx = ctx
        self._frames_json: dict[tuple[int, str, str], bytes] = {}

    # -- helpers --------------------------------------------------------------------------
    def _where(self, request: Request) -> tuple[str, str]:
        s, p = request.path_params["session"], request.path_params["participant"]
        self.ctx.index.frames(s, p)  # 404 for an unknown session or participant
        return s, p

    def _annotator(self, name: Any) -> str:
        if name is None or name == "":
            if self.ctx.annotator is None:
                raise ApiError(422, "no annotator given (and the server was started without --annotator)")
            return self.ctx.annotator
        return check_annotator(name, self.ctx.index.sources())

    def _layer_names(self, session: str, participant: str) -> list[str]:
        return [k.annotator for k in self.ctx.journal.layers(session=session, participant=participant)]

    def _codes(self, session: str, participant: str, name: str) -> CodeArray:
        """A source's labels, or an annotator's layer (its committed labels + the journal)."""
        sources = self.ctx.index.sources()
        kind = sources.get(name)
        tracks = self.ctx.index.tracks(session, participant)
        if kind is not None and kind is not LabelKind.MANUAL:
            track = tracks.get(name)
            return track.codes if track is not None else empty_codes(self.ctx.index.frame_count(session, participant))
        annotators = {k.annotator for k in self.ctx.journal.layers(session=session)}
        if self.ctx.annotator is not None:
            annotators.add(self.ctx.annotator)
        if kind is LabelKind.MANUAL or name in annotators:
            return self.ctx.journal.layer(LayerKey(session, participant, name)).codes
        known = sorted(set(sources) | annotators)
        raise NotFoundError("label source or annotator", name, available=known)

    # -- GET ------------------------------------------------------------------------------
    def index_html(self, request: Request) -> Response:
        page = STATIC_DIR / "index.html"
        if not page.is_file():
            return _error(404, "the UI is not installed (gazelog/annotation_tool/static/index.html)")
        return FileResponse(page, media_type="text/html; charset=utf-8", headers={"Cache-Control": "no-cache"})

    def info(self, request: Request) -> Response:
        idx = self.ctx.index
        sessions = []
        for info in idx.sessions():
            parts = []
            for p in idx.participants(info.id):
                ft = idx.frames(info.id, p)
                parts.append({"id": p, "frames": ft.n, "images": ft.video is not None, "stream": ft.stream})
            sessions.append({"id": info.id, "participants": parts})
        return json_response(
            {
                "dataset": idx.root.resolve().name,
                "annotator": self.ctx.annotator,
                "version": __version__,
                "cues": [
                    {"value": c.value, "name": c.display_name, "hotkey": c.hotkey, "color": c.colour} for c in CUES
                ],
                "sessions": sessions,
            }
        )

    def frames(self, request: Request) -> Response:
        s, p = self._where(request)
        idx = self.ctx.index
        key = (idx.refresh(), s, p)
        body = self._frames_json.get(key)
        if body is None:
            ft = idx.frames(s, p)
            gaze = idx.gaze(s, p)
            t0 = int(ft.t_ns[0]) if ft.n else 0
            data = {
                "n": ft.n,
                "stream": ft.stream,
                "t0_ns": str(t0),
                "t_ms": np.round((ft.t_ns - t0) / 1e6, 3).tolist(),
                "frame_index": ft.frame_index.tolist(),
                "width": ft.width,
                "height": ft.height,
                "rate_hz": round(ft.rate_hz, 6),
                "images": ft.video is not None,
                "gaze": {"x": _floats(gaze.x, 6), "y": _floats(gaze.y, 6), "confidence": _floats(gaze.confidence, 4)},
                "fixations": [{"start": a, "stop": b} for a, b in idx.fixations(s, p)],
            }
            body = json.dumps(data, separators=(",", ":"), allow_nan=False).encode()
            self._frames_json[key] = body
        return Response(body, media_type="application/json")

    def frame_image(self, request: Request) -> Response:
        s, p = self._where(request)
        m = _FRAME_NAME.match(request.path_params["name"])
        if m is None:
            raise ApiError(404, "no such frame image (expected <position>.jpg)")
        ft = self.ctx.index.frames(s, p)
        pos = int(m.group(1))
        if pos >= ft.n:
            raise ApiError(404, f"frame position {pos} out of range (the video has {ft.n} frames)", n=ft.n)
        if ft.video is None:
            raise ApiError(404, f"the dataset has no images for {ft.stream!r}", images=False)
        w_text = request.query_params.get("w")
        width: int | None = None
        if w_text is not None:
            if not _WIDTH.match(w_text):
                raise ApiError(422, "w must be a positive integer (pixels)", field="w")
            width = int(w_text)
        src = self.ctx.images.source(ft)
        data = src.jpeg(pos, width)
        src.read_ahead(pos, width)
        return Response(data, media_type="image/jpeg", headers={"Cache-Control": "private, max-age=3600"})

    def labels(self, request: Request) -> Response:
        s, p = self._where(request)
        name = request.query_params.get("annotator")
        annotator = self._annotator(name) if name or self.ctx.annotator else None
        idx, journal = self.ctx.index, self.ctx.journal
        tracks: list[tuple[tuple[int, str], dict[str, Any]]] = []
        seen: set[str] = set()
        sources = idx.sources()
        layer_names = set(self._layer_names(s, p))
        for src, track in idx.tracks(s, p).items():
            seen.add(src)
            if src == annotator:
                continue
            if track.kind is LabelKind.MANUAL and src in layer_names:
                view = journal.layer(LayerKey(s, p, src))
                codes, pending = view.codes, view.pending
            else:
                codes, pending = track.codes, False
            item = {"source": src, "kind": track.kind.value, "runs": runs_json(codes), "pending": pending}
            tracks.append(((_KIND_ORDER[track.kind], src), item))
        for name_ in sorted(layer_names - seen - {annotator}):
            if sources.get(name_, LabelKind.MANUAL) is not LabelKind.MANUAL:
                continue
            view = journal.layer(LayerKey(s, p, name_))
            item = {
                "source": name_,
                "kind": LabelKind.MANUAL.value,
                "runs": runs_json(view.codes),
                "pending": view.pending,
            }
            tracks.append(((_KIND_ORDER[LabelKind.MANUAL], name_), item))
        out: dict[str, Any] = {"tracks": [t for _, t in sorted(tracks, key=lambda x: x[0])]}
        if annotator is not None:
            out["layer"] = layer_json(journal.layer(LayerKey(s, p, annotator)))
        return json_response(out)

    def agreement_view(self, request: Request) -> Response:
        s, p = self._where(request)
        a, b = request.query_params.get("a"), request.query_params.get("b")
        if not a or not b:
            raise ApiError(422, "agreement needs ?a=SOURCE&b=SOURCE")
        ca, cb = self._codes(s, p, a), self._codes(s, p, b)
        res = agreement(values(ca), values(cb))
        j = res.to_json()
        return json_response(
            {
                "a": a,
                "b": b,
                "n": res.n,
                "excluded": res.n_excluded,
                "kappa": j["kappa"],
                "agreement": j["observed"],
                "expected": j["expected"],
                "cues": j["cues"],
                "confusion": j["confusion"],
                "per_cue": j["per_cue"],
            }
        )

    # -- POST -----------------------------------------------------------------------------
    async def _body(self, request: Request) -> dict[str, Any]:
        size = 0
        chunks: list[bytes] = []
        async for chunk in request.stream():
            size += len(chunk)
            if size > MAX_BODY:
                raise ApiError(413, f"request body over {MAX_BODY} bytes", limit=MAX_BODY)
            chunks.append(chunk)
        try:
            body = json.loads(b"".join(chunks) or b"null")
        except ValueError:
            raise ApiError(400, "the body is not JSON") from None
        if not isinstance(body, dict):
            raise ApiError(422, "the body must be a JSON object")
        return body

    async def edits(self, request: Request) -> Response:
        body = await self._body(request)
        return await run_in_threadpool(self._write, request, body, "set")

    async def undo(self, request: Request) -> Response:
        body = await self._body(request)
        return await run_in_threadpool(self._write, request, body, "undo")

    async def redo(self, request: Request) -> Response:
        body = await self._body(request)
        return await run_in_threadpool(self._write, request, body, "redo")

    def _write(self, request: Request, body: dict[str, Any], op: str) -> Response:
        s, p = self._where(request)
        annotator = self._annotator(body.get("annotator"))
        base = _int(body, "base_revision")
        key = LayerKey(s, p, annotator)
        change: Change
        if op == "set":
            start, stop = _int(body, "start"), _int(body, "stop")
            cue = body.get("cue")
            if cue is not None and (not isinstance(cue, str) or cue not in CUE_VALUES):
                raise ApiError(422, f"unknown cue {cue!r}", field="cue", cues=[c.value for c in CUES])
            change = self.ctx.journal.edit(
                key, base_revision=base, start=start, stop=stop, cue=None if cue is None else GazeCue(cue)
            )
        elif op == "undo":
            change = self.ctx.journal.undo(key, base_revision=base)
        else:
            change = self.ctx.journal.redo(key, base_revision=base)
        return json_response(
            {"revision": change.layer.revision, "layer": layer_json(change.layer), "range": [change.start, change.stop]}
        )


# -- errors -----------------------------------------------------------------------------------
async def _api_error(request: Request, exc: Exception) -> Response:
    assert isinstance(exc, ApiError)
    return _error(exc.status, exc.message, **exc.fields)


async def _gazelog_error(request: Request, exc: Exception) -> Response:
    assert isinstance(exc, GazelogError)
    if isinstance(exc, ConflictError):
        return _error(409, str(exc), revision=exc.found, expected=exc.expected)
    if isinstance(exc, NotFoundError):
        return _error(404, str(exc), available=list(exc.available[:50]))
    if isinstance(exc, InvalidDataError | UsageError):
        return _error(422, str(exc))
    return _error(500, str(exc))


async def _http_error(request: Request, exc: Exception) -> Response:
    assert isinstance(exc, HTTPException)
    return _error(exc.status_code, str(exc.detail))


async def _server_error(request: Request, exc: Exception) -> Response:
    return _error(500, f"internal error: {type(exc).__name__}: {exc}")


class _Static(StaticFiles):
    """The UI's files, from the package folder only (StaticFiles refuses paths that leave it)."""


def create_app(ctx: ToolContext, *, hosts: Iterable[str], static_dir: Path = STATIC_DIR) -> ASGIApp:
    """The ASGI app: the :class:`Guard` around the routes."""
    api = Api(ctx)
    sp = "/api/sessions/{session}/{participant}"
    static = _Static(directory=static_dir, check_dir=False)
    routes = [
        Route("/", api.index_html, methods=["GET", "HEAD"]),
        Route("/api/info", api.info, methods=["GET", "HEAD"]),
        Route(f"{sp}/frames", api.frames, methods=["GET", "HEAD"]),
        Route(f"{sp}/frames/{{name}}", api.frame_image, methods=["GET", "HEAD"]),
        Route(f"{sp}/labels", api.labels, methods=["GET", "HEAD"]),
        Route(f"{sp}/agreement", api.agreement_view, methods=["GET", "HEAD"]),
        Route(f"{sp}/edits", api.edits, methods=["POST"]),
        Route(f"{sp}/undo", api.undo, methods=["POST"]),
        Route(f"{sp}/redo", api.redo, methods=["POST"]),
        Route("/api/{rest:path}", _no_api, methods=["GET", "HEAD"]),
        Mount("/static", app=static, name="static"),
        # The UI may name its files relative to "/" too: the same folder, the same checks.
        Mount("/", app=static, name="root"),
    ]
    app = Starlette(
        routes=routes,
        exception_handlers={
            ApiError: _api_error,
            GazelogError: _gazelog_error,
            HTTPException: _http_error,
            Exception: _server_error,
        },
    )
    return Guard(app, hosts=hosts)


def _no_api(request: Request) -> Response:
    return _error(404, f"no API route {request.url.path!r}")
