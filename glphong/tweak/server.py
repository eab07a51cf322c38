"""The tweak page's server: a Starlette app on uvicorn, a WebSocket for the live image.

Routes: ``/`` (the page), ``/static/NAME`` (only the page's own files, looked up by exact
name in a table built at start, never by path), ``/ws`` (the live protocol of `protocol`),
``/snapshot.png`` (the current picture, PNG), ``/map/OBJECT/NAME.png`` (a thumbnail of a map of
an object's material: texture, normal_texture or emissive_texture) and ``/export.zip`` (the
scene as TOML with the edited shaders beside it).

Who may connect: as Jupyter does, a random token in the URL that ``glphong tweak`` prints.
Every request and the WebSocket need it, as ``?token=...`` or as the cookie the first
request with it sets; ``token=None`` (``--no-token``) turns the check off.
"""

from __future__ import annotations

import asyncio
import collections
import contextlib
import hmac
import json
import secrets
import socket
import threading
from collections.abc import Iterator, Sequence
from pathlib import Path
from urllib.parse import quote, urlsplit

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
_CONTENT_TYPES = {
    ".html": "text/html; charset=utf-8",
    ".js": "text/javascript; charset=utf-8",
    ".css": "text/css; charset=utf-8",
    ".svg": "image/svg+xml",
    ".txt": "text/plain; charset=utf-8",
}
_SECURITY_HEADERS = {
    "Cache-Control": "no-store",
    "X-Content-Type-Options": "nosniff",
    "Referrer-Policy": "no-referrer",
    # Nothing outside this server is loaded; frames arrive as blob: URLs.
    "Content-Security-Policy": "default-src 'self'; img-src 'self' blob:; connect-src 'self'; "
    "style-src 'self'; script-src 'self'; frame-ancestors 'none'",
}
DEFAULT_HOSTS = ("127.0.0.1", "localhost", "[::1]")
#: Messages waiting for one page, at most (past it the oldest go: a page that never reads).
MAX_QUEUED = 64


def new_token() -> str:
    """A random token for the page's URL (as Jupyter makes one)."""
    return secrets.token_hex(24)


def _coalesce_key(event: dict) -> tuple | None:
    """Messages that a newer one of the same key makes stale: the newest state, each file's
    newest text, the newest compile outcome, the newest pong."""
    kind = event.get("type")
    if kind in ("state", "modes", "pong"):
        return (kind,)
    if kind in ("compiled", "shader_error"):
        return ("compile",)
    if kind == "source":
        return ("source", event.get("file"))
    return None


class _Outbox:
    """Messages waiting for one page, bounded like frames are. A new frame replaces an unsent
    older one, so a slow page gets the newest picture rather than a backlog; a newer state,
    source text or compile outcome replaces the unsent one it supersedes; and past
    `MAX_QUEUED` messages the oldest are dropped."""

    def __init__(self, limit: int = MAX_QUEUED):
        self.items: collections.deque = collections.deque()
        self.event = asyncio.Event()
        self.limit = limit
        self.dropped = 0

    def push(self, event: dict, payload: bytes | None = None) -> None:
        if payload is not None:
            self.items = collections.deque(i for i in self.items if i[1] is None)
        else:
            key = _coalesce_key(event)
            if key is not None:
                self.items = collections.deque(
                    i for i in self.items if i[1] is not None or _coalesce_key(i[0]) != key
                )
        self.items.append((event, payload))
        while len(self.items) > self.limit:
            self.items.popleft()
            self.dropped += 1
        self.event.set()

    async def pop(self):
        while not self.items:
            self.event.clear()
            await self.event.wait()
        return self.items.popleft()


def _static_table() -> dict:
    """name -> path of the page's own files: the only files this server ever sends."""
    return {p.name: p for p in STATIC_DIR.iterdir() if p.is_file() and p.suffix in _CONTENT_TYPES}


def create_app(
    session: TweakSession,
    *,
    allowed_hosts: Sequence[str] = DEFAULT_HOSTS,
    token: str | None = None,
    cookie: str = "glphong-tweak-token",
) -> Starlette:
    """The Starlette app serving `session` (started). `allowed_hosts`: Host header values
    accepted (a guard against DNS rebinding); "*" accepts any. `token`: what every request
    must carry (``?token=`` or the `cookie` set from it); None lets anyone in."""
    static = _static_table()

    def token_ok(conn) -> bool | None:
        """None: no token asked for or the cookie has it; True: the query has it (set the
        cookie); False: refused."""
        if token is None:
            return None
        given = conn.query_params.get("token")
        if given is not None and hmac.compare_digest(given.encode(), token.encode()):
            return True
        held = conn.cookies.get(cookie)
        if held is not None and hmac.compare_digest(held.encode(), token.encode()):
            return None
        return False

    class TokenMiddleware:
        def __init__(self, app):
            self.app = app

        async def __call__(self, scope, receive, send):
            if scope["type"] not in ("http", "websocket"):
                return await self.app(scope, receive, send)
            from starlette.requests import HTTPConnection

            verdict = token_ok(HTTPConnection(scope))
            if verdict is False:
                if scope["type"] == "websocket":
                    await send({"type": "websocket.close", "code": 1008, "reason": "a token is required"})
                    return
                response = PlainTextResponse(
                    "403: this page needs its token: open the URL that glphong tweak printed "
                    "(http://HOST:PORT/?token=...)",
                    status_code=403,
                    headers=_SECURITY_HEADERS,
                )
                return await response(scope, receive, send)
            if verdict is True and scope["type"] == "http":

                async def send_with_cookie(message):
                    if message["type"] == "http.response.start":
                        headers = list(message.get("headers", []))
                        headers.append(
                            (
                                b"set-cookie",
                                f"{cookie}={quote(token or '')}; Path=/; HttpOnly; SameSite=Strict".encode(
                                    "latin-1"
                                ),
                            )
                        )
                        message = {**message, "headers": headers}
                    await send(message)

                return await self.app(scope, receive, send_with_cookie)
            return await self.app(scope, receive, send)

    def page_file(name: str) -> Response:
        path = static.get(name)
        if path is None:
            return PlainTextResponse("not found", status_code=404, headers=_SECURITY_HEADERS)
        return FileResponse(path, media_type=_CONTENT_TYPES[path.suffix], headers=_SECURITY_HEADERS)

    page_html = (STATIC_DIR / "index.html").read_text(encoding="utf-8")

    async def index(request: Request) -> Response:
        # A new nonce on every load: the only inline styles allowed are the editor's own
        # <style> elements, which carry it (CodeMirror's EditorView.cspNonce).
        nonce = secrets.token_urlsafe(18)
        policy = _SECURITY_HEADERS["Content-Security-Policy"].replace(
            "style-src 'self'", f"style-src 'self' 'nonce-{nonce}'"
        )
        return Response(
            page_html.replace("{{CSP_NONCE}}", nonce),
            media_type=_CONTENT_TYPES[".html"],
            headers={**_SECURITY_HEADERS, "Content-Security-Policy": policy},
        )

    async def static_file(request: Request) -> Response:
        return page_file(request.path_params["name"])

    async def snapshot(request: Request) -> Response:
        try:
            data = await asyncio.wrap_future(session.request_image("png"))
        except GlphongError as exc:
            return PlainTextResponse(
                f"cannot render the picture: {exc}", status_code=409, headers=_SECURITY_HEADERS
            )
        return Response(
            data,
            media_type="image/png",
            headers={**_SECURITY_HEADERS, "Content-Disposition": 'attachment; filename="glphong-tweak.png"'},
        )

    async def material_map(request: Request) -> Response:
        try:
            data = await asyncio.to_thread(
                session.map_png, request.path_params["index"], request.path_params["name"]
            )
        except GlphongError as exc:
            return PlainTextResponse(f"no such map: {exc}", status_code=404, headers=_SECURITY_HEADERS)
        return Response(data, media_type="image/png", headers=_SECURITY_HEADERS)

    async def export(request: Request) -> Response:
        from .export import export_zip

        scene, shading, sources, uniforms = session.snapshot()
        try:
            data = await asyncio.to_thread(export_zip, scene, shading, sources, uniforms)
        except GlphongError as exc:
            return PlainTextResponse(
                f"cannot export the scene: {exc}", status_code=409, headers=_SECURITY_HEADERS
            )
        return Response(
            data,
            media_type="application/zip",
            headers={**_SECURITY_HEADERS, "Content-Disposition": 'attachment; filename="glphong-scene.zip"'},
        )

    async def live(websocket: WebSocket) -> None:
        origin = websocket.headers.get("origin")
        if origin and not _same_origin(origin, websocket.headers.get("host", "")):
            await websocket.close(code=1008, reason="cross-origin connections are refused")
            return
        await websocket.accept()
        loop = asyncio.get_running_loop()
        outbox = _Outbox()
        outbox.push(session.init_message())

        def deliver(event: dict, payload: bytes | None) -> None:  # on the render thread
            with contextlib.suppress(RuntimeError):  # the loop has closed: the page is gone
                loop.call_soon_threadsafe(outbox.push, event, payload)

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
                msg = None
                try:
                    msg = parse_message(raw)
                    reply = session.handle(cid, msg)
                except ProtocolError as exc:
                    reply = {"type": "error", "message": str(exc), "seq": exc.seq}
                if reply is not None:
                    outbox.push(reply)
                if msg is not None and msg["type"] == "set" and reply is not None:
                    # A change the scene refused: the page goes back to what is drawn.
                    outbox.push(session.state_message())
        except WebSocketDisconnect:
            pass
        finally:
            session.disconnect(cid)
            sender.cancel()

    async def favicon(request: Request) -> Response:
        return Response(status_code=204, headers=_SECURITY_HEADERS)

    async def not_found(request: Request, exc) -> Response:
        return PlainTextResponse("not found", status_code=404, headers=_SECURITY_HEADERS)

    routes = [
        Route("/", index),
        Route("/static/{name}", static_file),
        Route("/snapshot.png", snapshot),
        Route("/map/{index:int}/{name}.png", material_map),
        Route("/export.zip", export),
        Route("/favicon.ico", favicon),
        WebSocketRoute("/ws", live),
    ]
    middleware = (
        []
        if "*" in allowed_hosts
        else [Middleware(TrustedHostMiddleware, allowed_hosts=list(allowed_hosts), www_redirect=False)]
    )
    middleware.append(Middleware(TokenMiddleware))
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


def cookie_name(port: int) -> str:
    """The token cookie of the server on `port` (cookies are shared across ports)."""
    return f"glphong-tweak-token-{port}"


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
        raise GlphongError(
            f"--host {host} --port {port}: cannot listen there: {exc.strerror or exc}"
        ) from None
    sock.listen(128)
    sock.set_inheritable(True)
    return sock


def uvicorn_server(app, sock: socket.socket):
    import uvicorn
    from uvicorn.config import WS_PROTOCOLS

    ws = "websockets-sansio" if "websockets-sansio" in WS_PROTOCOLS else "auto"
    # uvicorn drops a message over ws_max_size without a reply; ours is larger than the
    # protocol's own limit so that the page gets a clear "too large" error instead.
    config = uvicorn.Config(
        app,
        log_level="warning",
        lifespan="off",
        ws=ws,
        ws_max_size=4 * MAX_MESSAGE_BYTES,
        ws_per_message_deflate=False,
        access_log=False,
        # Open pages must not hold Ctrl-C up (asyncio.wait_for takes a float).
        timeout_graceful_shutdown=0.5,  # type: ignore[arg-type]
    )
    return uvicorn.Server(config)


class TweakServer:
    """The app on uvicorn in a background thread (for tests, benchmarks and notebooks).

    ``with TweakServer(session, port=0) as server: server.url``"""

    def __init__(
        self, session: TweakSession, host: str = "127.0.0.1", port: int = 0, token: str | None = "new"
    ):
        self.session = session
        self.sock = bind(host, port)
        self.host, self.port = host, self.sock.getsockname()[1]
        self.token = new_token() if token == "new" else token
        self.cookie = cookie_name(self.port)
        app = create_app(
            session, allowed_hosts=allowed_hosts_for(host, self.port), token=self.token, cookie=self.cookie
        )
        self.server = uvicorn_server(app, self.sock)
        self._thread = threading.Thread(
            target=self.server.run, kwargs={"sockets": [self.sock]}, name="glphong-tweak-server", daemon=True
        )

    @property
    def url(self) -> str:
        """The page's URL, with its token."""
        host = f"[{self.host}]" if ":" in self.host else self.host
        return f"http://{host}:{self.port}/" + (f"?token={self.token}" if self.token else "")

    def start(self) -> TweakServer:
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

    def __enter__(self) -> TweakServer:
        return self.start()

    def __exit__(self, *exc) -> None:
        self.stop()


@contextlib.contextmanager
def serve(
    scene,
    shading: str = "phong",
    *,
    backend: str = "auto",
    shader_dir=None,
    host: str = "127.0.0.1",
    port: int = 0,
    token: str | None = "new",
    **limits,
) -> Iterator[TweakServer]:
    """A started `TweakSession` for `scene` behind a started `TweakServer` (``.url`` with
    its token, ``.token``, ``.session``); both stop when the block ends. token: "new" (a
    random one), a string, or None (no token). limits: frame_timeout, memory_limit.
    Raises `BackendUnavailable` without GL."""
    session = TweakSession(scene, shading, backend=backend, shader_dir=shader_dir, **limits).start()
    try:
        with TweakServer(session, host, port, token=token) as server:
            yield server
    finally:
        session.close()
