"""The tweak page's server: a Starlette app on uvicorn, a WebSocket for the live image.

Routes: ``/`` (the page), ``/static/NAME`` (only the page's own files, looked up by exact
name in a table built at start, never by path), ``/ws`` (the live protocol of `protocol`),
``/snapshot.png`` (the current picture, PNG) and ``/export.zip`` (the scene as TOML with the
edited shaders beside it).
"""

from __future__ import annotations

import asyncio
import collections
import contextlib
import json
import socket
import threading
from pathlib import Path
from typing import Iterator, Optional, Sequence
from urllib.parse import urlsplit

from starlette.applications import Starlette
from starlette.middleware import Middleware
from starlette.middleware.trustedhost import TrustedHostMiddleware
from starlette.requests import Request
from starlette.responses import FileResponse, PlainTextResponse, Response
from starlette.routing import Route, WebSocketRoute
from starlette.websockets import WebSocket, WebSocketDisconnect

from ..errors import GlphongError
from .protocol import MAX_MESSAGE_BYTES, ProtocolError, pack_frame, parse_message
from .session import TweakSession

STATIC_DIR = Path(__file__).resolve().parent / "static"
_CONTENT_TYPES = {".html": "text/html; charset=utf-8", ".js": "text/javascript; charset=utf-8",
                  ".css": "text/css; charset=utf-8", ".svg": "image/svg+xml"}
_SECURITY_HEADERS = {
    "Cache-Control": "no-store",
    "X-Content-Type-Options": "nosniff",
    "Referrer-Policy": "no-referrer",
    # Nothing outside this server is loaded; frames arrive as blob: URLs.
    "Content-Security-Policy": "default-src 'self'; img-src 'self' blob:; connect-src 'self'; "
                               "style-src 'self'; script-src 'self'; frame-ancestors 'none'",
}
DEFAULT_HOSTS = ("127.0.0.1", "localhost", "[::1]")


class _Outbox:
    """Messages waiting for one page. A new frame replaces an unsent older one, so a slow
    page gets the newest picture rather than a backlog."""

    def __init__(self):
        self.items: collections.deque = collections.deque()
        self.event = asyncio.Event()

    def push(self, event: dict, payload: Optional[bytes] = None) -> None:
        if payload is not None:
            self.items = collections.deque(i for i in self.items if i[1] is None)
        self.items.append((event, payload))
        self.event.set()

    async def pop(self):
        while not self.items:
            self.event.clear()
            await self.event.wait()
        return self.items.popleft()


def _static_table() -> dict:
    """name -> path of the page's own files: the only files this server ever sends."""
    return {p.name: p for p in STATIC_DIR.iterdir() if p.is_file() and p.suffix in _CONTENT_TYPES}


def create_app(session: TweakSession, *, allowed_hosts: Sequence[str] = DEFAULT_HOSTS) -> Starlette:
    """The Starlette app serving `session` (started). `allowed_hosts`: Host header values
    accepted (a guard against DNS rebinding); "*" accepts any."""
    static = _static_table()

    def page_file(name: str) -> Response:
        path = static.get(name)
        if path is None:
            return PlainTextResponse("not found", status_code=404, headers=_SECURITY_HEADERS)
        return FileResponse(path, media_type=_CONTENT_TYPES[path.suffix], headers=_SECURITY_HEADERS)

    async def index(request: Request) -> Response:
        return page_file("index.html")

    async def static_file(request: Request) -> Response:
        return page_file(request.path_params["name"])

    async def snapshot(request: Request) -> Response:
        try:
            data = await asyncio.wrap_future(session.request_image("png"))
        except GlphongError as exc:
            return PlainTextResponse(f"cannot render the picture: {exc}", status_code=409,
                                     headers=_SECURITY_HEADERS)
        return Response(data, media_type="image/png", headers={
            **_SECURITY_HEADERS, "Content-Disposition": 'attachment; filename="glphong-tweak.png"'})

    async def export(request: Request) -> Response:
        from .export import export_zip

        scene, shading, sources, uniforms = session.snapshot()
        try:
            data = await asyncio.to_thread(export_zip, scene, shading, sources, uniforms)
        except GlphongError as exc:
            return PlainTextResponse(f"cannot export the scene: {exc}", status_code=409,
                                     headers=_SECURITY_HEADERS)
        return Response(data, media_type="application/zip", headers={
            **_SECURITY_HEADERS, "Content-Disposition": 'attachment; filename="glphong-scene.zip"'})

    async def live(websocket: WebSocket) -> None:
        origin = websocket.headers.get("origin")
        if origin and not _same_origin(origin, websocket.headers.get("host", "")):
            await websocket.close(code=1008, reason="cross-origin connections are refused")
            return
        await websocket.accept()
        loop = asyncio.get_running_loop()
        outbox = _Outbox()
        outbox.push(session.init_message())

        def deliver(event: dict, payload: Optional[bytes]) -> None:  # on the render thread
            try:
                loop.call_soon_threadsafe(outbox.push, event, payload)
            except RuntimeError:  # the loop has closed: the page is gone
                pass

        cid = session.connect(deliver)
        sender = asyncio.create_task(_send_loop(websocket, outbox))
        try:
            while True:
                message = await websocket.receive()
                if message["type"] == "websocket.disconnect":
                    break
                raw = message.get("text")
                if raw is None:
                    raw = message.get("bytes")
                try:
                    reply = session.handle(cid, parse_message(raw))
                except ProtocolError as exc:
                    reply = {"type": "error", "message": str(exc), "seq": exc.seq}
                if reply is not None:
                    outbox.push(reply)
        except WebSocketDisconnect:
            pass
        finally:
            session.disconnect(cid)
            sender.cancel()

    async def favicon(request: Request) -> Response:
        return Response(status_code=204, headers=_SECURITY_HEADERS)

    async def not_found(request: Request, exc) -> Response:
        return PlainTextResponse("not found", status_code=404, headers=_SECURITY_HEADERS)

    routes = [Route("/", index), Route("/static/{name}", static_file),
              Route("/snapshot.png", snapshot), Route("/export.zip", export),
              Route("/favicon.ico", favicon),
              WebSocketRoute("/ws", live)]
    middleware = [] if "*" in allowed_hosts else [
        Middleware(TrustedHostMiddleware, allowed_hosts=list(allowed_hosts), www_redirect=False)]
    return Starlette(routes=routes, middleware=middleware, exception_handlers={404: not_found})


async def _send_loop(websocket: WebSocket, outbox: _Outbox) -> None:
    try:
        while True:
            event, payload = await outbox.pop()
            if payload is None:
                await websocket.send_text(json.dumps(event, separators=(",", ":")))
            else:
                await websocket.send_bytes(pack_frame(event, payload))
    except (WebSocketDisconnect, RuntimeError, ConnectionError):
        pass  # the page went away; the receive loop ends the connection


def _same_origin(origin: str, host: str) -> bool:
    try:
        parts = urlsplit(origin)
    except ValueError:
        return False
    return parts.scheme in ("http", "https") and parts.netloc.lower() == host.lower()


def allowed_hosts_for(host: str, port: int) -> list:
    """Host header values to accept for a server bound to `host`."""
    if host in ("0.0.0.0", "::", ""):
        return ["*"]  # asked to listen everywhere: any name may reach it
    hosts = set(DEFAULT_HOSTS) | {host, f"[{host}]" if ":" in host else host}
    return sorted(hosts)


def bind(host: str, port: int) -> socket.socket:
    """A listening socket on host:port (port 0: a free one)."""
    family = socket.AF_INET6 if ":" in host else socket.AF_INET
    sock = socket.socket(family, socket.SOCK_STREAM)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    try:
        sock.bind((host, port))
    except OSError as exc:
        sock.close()
        raise GlphongError(f"--host {host} --port {port}: cannot listen there: {exc.strerror or exc}") from None
    sock.listen(128)
    sock.set_inheritable(True)
    return sock


def uvicorn_server(app, sock: socket.socket):
    import uvicorn
    from uvicorn.config import WS_PROTOCOLS

    ws = "websockets-sansio" if "websockets-sansio" in WS_PROTOCOLS else "auto"
    # uvicorn drops a message over ws_max_size without a reply; ours is larger than the
    # protocol's own limit so that the page gets a clear "too large" error instead.
    config = uvicorn.Config(app, log_level="warning", lifespan="off", ws=ws,
                            ws_max_size=4 * MAX_MESSAGE_BYTES, ws_per_message_deflate=False,
                            access_log=False)
    return uvicorn.Server(config)


class TweakServer:
    """The app on uvicorn in a background thread (for tests, benchmarks and notebooks).

    ``with TweakServer(session, port=0) as server: server.url``"""

    def __init__(self, session: TweakSession, host: str = "127.0.0.1", port: int = 0):
        self.session = session
        self.sock = bind(host, port)
        self.host, self.port = host, self.sock.getsockname()[1]
        app = create_app(session, allowed_hosts=allowed_hosts_for(host, self.port))
        self.server = uvicorn_server(app, self.sock)
        self._thread = threading.Thread(target=self.server.run, kwargs={"sockets": [self.sock]},
                                        name="glphong-tweak-server", daemon=True)

    @property
    def url(self) -> str:
        host = f"[{self.host}]" if ":" in self.host else self.host
        return f"http://{host}:{self.port}/"

    def start(self) -> "TweakServer":
        import time

        self._thread.start()
        deadline = time.monotonic() + 20
        while not self.server.started:
            if not self._thread.is_alive() or time.monotonic() > deadline:
                raise GlphongError("tweak: the server did not start")
            time.sleep(0.01)
        return self

    def stop(self) -> None:
        self.server.should_exit = True
        self._thread.join(timeout=10)
        self.sock.close()

    def __enter__(self) -> "TweakServer":
        return self.start()

    def __exit__(self, *exc) -> None:
        self.stop()


@contextlib.contextmanager
def serve(scene, shading: str = "phong", *, backend: str = "auto", shader_dir=None,
          host: str = "127.0.0.1", port: int = 0) -> Iterator[TweakServer]:
    """A started `TweakSession` for `scene` behind a started `TweakServer` (``.url``,
    ``.session``); both stop when the block ends. Raises `BackendUnavailable` without GL."""
    session = TweakSession(scene, shading, backend=backend, shader_dir=shader_dir).start()
    try:
        with TweakServer(session, host, port) as server:
            yield server
    finally:
        session.close()
