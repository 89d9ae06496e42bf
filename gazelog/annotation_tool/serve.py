"""Running the tool: open the dataset and the journal, bind the socket, serve with uvicorn
until SIGINT or SIGTERM, then (optionally) commit.

The socket is bound here, before uvicorn starts, so that the real port (``port=0`` picks a
free one) is known for the Host/Origin checks and for the URL the CLI prints, and so that a
port in use is a clear error before anything is served.
"""

from __future__ import annotations

import asyncio
import errno
import signal
import socket
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from types import FrameType
from typing import Any

from gazelog.annotation_tool.commit import CommitResult, commit_journal
from gazelog.annotation_tool.frames import FrameImages
from gazelog.annotation_tool.journal import Journal, journal_path
from gazelog.annotation_tool.server import ToolContext, create_app, own_hosts
from gazelog.annotation_tool.tracks import DatasetIndex, check_annotator
from gazelog.errors import UsageError


@dataclass(frozen=True)
class ServeResult:
    url: str
    #: What was committed at exit (empty with ``commit=False``).
    committed: tuple[CommitResult, ...]


def bind(host: str, port: int) -> socket.socket:
    """A listening TCP socket on ``host:port`` (:class:`UsageError` when the port is taken).

    Made with ``proto=IPPROTO_TCP`` and ``TCP_NODELAY``: asyncio turns Nagle's algorithm off
    only on sockets whose ``proto`` says TCP, and with it on, a response written in two parts
    (uvicorn writes the headers, then the body) waits ~40 ms for the client's delayed ACK on
    a keep-alive connection."""
    family = socket.AF_INET6 if ":" in host else socket.AF_INET
    sock = socket.socket(family, socket.SOCK_STREAM, socket.IPPROTO_TCP)
    try:
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        sock.bind((host, port))
        sock.listen(128)
    except OSError as exc:
        sock.close()
        if exc.errno == errno.EADDRINUSE:
            raise UsageError(f"port {port} on {host} is in use; pick another with --port (0: any free port)") from None
        raise UsageError(f"cannot listen on {host}:{port}: {exc.strerror or exc}") from None
    return sock


def url_of(host: str, port: int) -> str:
    shown = f"[{host}]" if ":" in host else host
    return f"http://{shown}:{port}/"


def open_context(root: Path, *, sessions: Sequence[str] | None, annotator: str | None) -> ToolContext:
    index = DatasetIndex(root, sessions)
    try:
        if annotator is not None:
            check_annotator(annotator, index.sources())
        journal = Journal(journal_path(root), index)
    except BaseException:
        index.close()
        raise
    try:
        journal.check_frames()
    except BaseException:
        journal.close()
        index.close()
        raise
    return ToolContext(index=index, journal=journal, images=FrameImages(), annotator=annotator)


def serve(
    root: Path,
    *,
    sessions: Sequence[str] | None = None,
    annotator: str | None = None,
    host: str = "127.0.0.1",
    port: int = 8765,
    commit: bool = True,
    on_ready: Callable[[str], None] | None = None,
) -> ServeResult:
    """Serve the tool until SIGINT/SIGTERM (or until a served request stops it); ``on_ready``
    gets the URL once the socket listens. Commits the pending layers at exit if ``commit``."""
    import uvicorn

    ctx = open_context(Path(root), sessions=sessions, annotator=annotator)
    try:
        sock = bind(host, port)
        real_port = int(sock.getsockname()[1])
        url = url_of(host, real_port)
        app = create_app(ctx, hosts=own_hosts(host, real_port))
        config = uvicorn.Config(
            app,
            log_level="warning",
            access_log=False,
            lifespan="off",
            server_header=False,
            timeout_graceful_shutdown=5,
        )
        server = uvicorn.Server(config)
        stop_signals: list[int] = []

        def stop(sig: int, frame: FrameType | None) -> None:
            # uvicorn installs its own handlers while serving and re-raises the signal when it
            # has shut down; this one takes that re-raise (and any signal before or after
            # serving), so the process lives on to commit.
            stop_signals.append(sig)
            server.should_exit = True

        previous: dict[signal.Signals, Any] = {}
        for sig in (signal.SIGINT, signal.SIGTERM):
            previous[sig] = signal.signal(sig, stop)
        try:
            if on_ready is not None:
                on_ready(url)
            with sock:
                asyncio.run(server.serve(sockets=[sock]))
        finally:
            for sig, handler in previous.items():
                signal.signal(sig, handler)
        ctx.images.close()
        committed: list[CommitResult] = []
        if commit:
            committed = commit_journal(ctx.index, ctx.journal, sessions=sessions)
        return ServeResult(url, tuple(committed))
    finally:
        ctx.images.close()
        ctx.journal.close()
        ctx.index.close()
