"""The ``glphong tweak`` and ``glphong watch`` sub-commands (registered by glphong.cli).

Importing this module is cheap: the server stack (Starlette, uvicorn) loads only when
``tweak`` runs.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from ..renderer import GL_BACKENDS

#: The page and the watch edit GLSL: a backend that runs it.
GL_BACKEND_CHOICES = ("auto",) + GL_BACKENDS

LOOPBACK = ("127.0.0.1", "localhost", "::1")


def _bounded(kind, low, high, what):
    """An argparse type: a `kind` number in [low, high], else a message naming `what`."""

    def parse(text: str):
        try:
            value = kind(text)
        except ValueError:
            value = None
        if value is None or not low <= value <= high:
            raise argparse.ArgumentTypeError(f"expected {what}, got {text!r}")
        return value

    return parse


_port = _bounded(int, 0, 65535, "a port number from 0 to 65535 (0: any free port)")
_interval = _bounded(float, 0.01, 60, "seconds between 0.01 and 60")
_timeout = _bounded(float, 0.1, 3600, "seconds between 0.1 and 3600")


def _memory(text: str) -> int:
    from .worker import parse_memory

    try:
        value = parse_memory(text)
    except ValueError:
        value = 0
    if not 64 * 1024**2 <= value <= 1024**4:
        raise argparse.ArgumentTypeError(f"expected a size from 64M to 1T such as 2G or 512M, got {text!r}")
    return value


def _add_limits(p) -> None:
    p.add_argument(
        "--frame-timeout",
        type=_timeout,
        default=5.0,
        metavar="SECONDS",
        help="seconds a compile or a frame may take before the renderer process is "
        "stopped and restarted with the last good program (default 5)",
    )
    p.add_argument(
        "--memory-limit",
        type=_memory,
        default=2 * 1024**3,
        metavar="SIZE",
        help="memory the renderer process may grow by while compiling or drawing, "
        "such as 2G or 512M (default 2G)",
    )


def register(subparsers) -> None:
    """Add ``tweak`` and ``watch`` to glphong's sub-command parsers."""
    from ..cli_options import add_scene_options

    p = _scene_command(
        subparsers,
        "tweak",
        "a live page: sliders, camera and GLSL editing",
        "Serve a local page showing the live render: switch shading, drag "
        "material and light sliders, orbit the camera, edit the GLSL (every edit "
        "recompiles), save PNG, export the scene.",
    )
    p.add_argument(
        "--port", type=_port, default=8765, help="port to listen on (default 8765; 0: any free port)"
    )
    p.add_argument(
        "--host",
        default="127.0.0.1",
        help="address to listen on (default "
        "127.0.0.1; another address makes the page reachable from the network)",
    )
    p.add_argument("--no-browser", action="store_true", help="do not open a browser")
    p.add_argument("--shading", help="starting mode: phong, gouraud, flat or one of --shaders")
    p.add_argument("--backend", choices=GL_BACKEND_CHOICES, default="auto")
    p.add_argument(
        "--shaders",
        metavar="DIR",
        help="start from your own GLSL: files here "
        "replace or add to the built-in ones (the folder itself is not changed)",
    )
    p.add_argument(
        "--no-token",
        action="store_true",
        help="let any local user or process use the page without the random token in its URL",
    )
    _add_limits(p)
    add_scene_options(p)
    p.set_defaults(func=cmd_tweak)

    p = _scene_command(
        subparsers,
        "watch",
        "re-render on every save of a shader file",
        "glslViewer-style hot reload: on every save of a file in DIR (or of "
        "INPUT) re-render to the PNG, print the time taken, or print compile "
        "errors as file:line: message.",
    )
    p.add_argument(
        "--shaders",
        metavar="DIR",
        required=True,
        help="the folder of GLSL to watch (NAME.vert + NAME.frag, lighting.glsl)",
    )
    p.add_argument("-o", "--output", required=True, help="PNG file to write on every change")
    p.add_argument("--shading", help="mode to draw (default: phong, or the scene file's)")
    p.add_argument("--backend", choices=GL_BACKEND_CHOICES, default="auto")
    p.add_argument(
        "--interval",
        type=_interval,
        default=0.2,
        metavar="SECONDS",
        help="seconds between polls of the files (default 0.2)",
    )
    _add_limits(p)
    add_scene_options(p)
    p.set_defaults(func=cmd_watch)


def _scene_command(subparsers, name: str, help: str, description: str):
    """A sub-command parser whose optional first argument is the scene input."""
    p = subparsers.add_parser(name, help=help, description=description)
    p.add_argument(
        "input", nargs="?", help="mesh, course .npy or scene .toml; the built-in model when omitted"
    )
    return p


def page_lights(scene):
    """`scene` with lights the page's sliders can move (`glphong.tweak.state.page_lights`;
    a `TweakSession` applies it to the scene it is given)."""
    from .state import page_lights as lights_for_the_page

    return lights_for_the_page(scene)


def cmd_tweak(args) -> int:
    import signal
    import threading
    import webbrowser

    from ..cli_options import input_scene
    from ..errors import GlphongError

    try:
        import starlette  # noqa: F401
        import uvicorn  # noqa: F401
        import websockets  # noqa: F401
    except ImportError as exc:
        raise GlphongError(
            f"tweak needs the server stack ({exc.name} is missing): pip install 'glphong[tweak]'"
        ) from None
    from .server import allowed_hosts_for, bind, cookie_name, create_app, new_token, uvicorn_server
    from .session import TweakSession

    scene, file_shading = input_scene(args)
    scene = page_lights(scene)
    shading = args.shading or file_shading or "phong"
    sock = bind(args.host, args.port)
    host, port = sock.getsockname()[:2]
    shown = f"[{args.host}]" if ":" in args.host else args.host
    token = None if args.no_token else new_token()
    url = f"http://{shown}:{port}/" + (f"?token={token}" if token else "")
    session = TweakSession(
        scene,
        shading,
        backend=args.backend,
        shader_dir=args.shaders,
        frame_timeout=args.frame_timeout,
        memory_limit=args.memory_limit,
    )
    # SIGTERM ends the command as Ctrl-C does (uvicorn handles both while it runs).
    previous = signal.signal(signal.SIGTERM, signal.default_int_handler)
    try:
        session.start()
        app = create_app(
            session, allowed_hosts=allowed_hosts_for(args.host, port), token=token, cookie=cookie_name(port)
        )
        server = uvicorn_server(app, sock)
        print(url, flush=True)
        print(f"glphong tweak: serving the page on {session.backend_name} (Ctrl-C to stop)", flush=True)
        if args.host not in LOOPBACK:
            print(
                f"glphong tweak: warning: listening on {args.host}: anyone who can reach this "
                f"machine {'and has the token ' if token else ''}can open the page and run "
                f"shaders on it",
                file=sys.stderr,
            )
        if not args.no_browser:
            threading.Timer(0.3, webbrowser.open, [url]).start()
        server.run(sockets=[sock])
    except KeyboardInterrupt:
        pass
    finally:
        signal.signal(signal.SIGTERM, previous)
        session.close()
        sock.close()
    return 0


def cmd_watch(args) -> int:
    from ..cli_options import scene_from_args
    from ..errors import InvalidValueError
    from .watch import Watcher

    folder = Path(args.shaders)
    if not folder.is_dir():
        raise InvalidValueError(f"--shaders: expected an existing folder, got {args.shaders!r}")
    watcher = Watcher(
        lambda: scene_from_args(args),
        Path(args.input) if args.input else None,
        folder,
        Path(args.output),
        shading=_shading_or_default(args),
        backend=args.backend,
        interval=args.interval,
        frame_timeout=args.frame_timeout,
        memory_limit=args.memory_limit,
    )
    watcher.run()
    return 0


def _shading_or_default(args) -> str:
    """--shading, else the scene file's, else phong; an unreadable scene file does not stop
    the watch from starting (it reports the error and waits for a fix)."""
    from ..errors import GlphongError
    from ..scenefile import scene_file_shading

    if args.shading:
        return args.shading
    try:
        return scene_file_shading(args.input) or "phong"
    except GlphongError:
        return "phong"
