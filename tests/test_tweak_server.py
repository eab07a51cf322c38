"""The tweak server (issue 5) on a real uvicorn at 127.0.0.1 with a free port: the live
protocol, validation replies, size limits, shader errors, coalescing, what is never served,
the PNG and the export."""

from __future__ import annotations

import dataclasses
import io
import json
import os
import socket
import subprocess
import sys
import time
import zipfile
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("starlette", reason="the tweak extra (starlette) is not installed")
pytest.importorskip("uvicorn", reason="the tweak extra (uvicorn) is not installed")
websockets_sync = pytest.importorskip(
    "websockets.sync.client", reason="the tweak extra (websockets >= 12) is not installed"
)

# After the skips above: without the tweak extra these imports are not reached.
import glphong  # noqa: E402
from glphong.knot import default_scene  # noqa: E402
from glphong.tweak.protocol import MAX_MESSAGE_BYTES, MAX_SOURCE_BYTES  # noqa: E402

from support.tweak import Page, decode  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
SIZE = 160


def small_scene(width=SIZE, height=SIZE):
    scene = default_scene()
    return dataclasses.replace(scene, camera=dataclasses.replace(scene.camera, width=width, height=height))


@pytest.fixture
def tweak_scene():
    """The scene of this module's `server` and `page` (tests/conftest.py)."""
    return small_scene()


# -- the protocol -----------------------------------------------------------------------------------


def test_init_describes_the_session_and_a_first_jpeg_follows(page):
    init = page.init
    assert init["state"]["shading"] == "phong"
    assert init["files"]["phong"] == ["lighting.glsl", "phong.vert", "phong.frag"]
    assert init["files"]["flat"] == ["lighting.glsl", "flat.vert", "flat.geom", "flat.frag"]
    assert "phong_lighting" in init["sources"]["lighting.glsl"]
    assert init["limits"]["max_source_bytes"] == MAX_SOURCE_BYTES
    assert len(init["state"]["lights"]) == 3
    header, data = page.expect("frame")
    assert data[:3] == b"\xff\xd8\xff" and header["format"] == "jpeg"
    assert (header["width"], header["height"]) == (SIZE, SIZE)
    assert decode(data).shape == (SIZE, SIZE, 3)


def test_a_slider_change_gives_a_new_image_that_acknowledges_it(page):
    _, before = page.frame()
    seq = page.send(type="set", kd=0.0, ks=0.0)
    header, after = page.frame(seq=seq)
    assert header["seq"] == seq
    assert after.mean() < before.mean() - 0.02  # no diffuse or specular light: darker
    seq = page.send(type="set", background=[1.0, 0.0, 0.0])
    _, red = page.frame(seq=seq)
    assert np.allclose(red[0, 0], [1, 0, 0], atol=0.05)  # the corner is background


def test_shading_and_lights_can_change(page):
    page.frame()
    seq = page.send(type="set", shading="flat", lights=[])
    header, image = page.frame(seq=seq)
    assert header["shading"] == "flat"
    seq = page.send(type="set", lights=[{"position": [0, 0, 30], "intensity": [1, 1, 1]}] * 5)
    header, lit = page.frame(seq=seq)
    assert lit.mean() > image.mean() + 0.02


BAD_MESSAGES = [
    ("not json at all", "not valid JSON"),
    ("[1, 2, 3]", "expected a JSON object"),
    ('{"seq": 1}', "type: expected one of"),
    ('{"type": "launch-missiles"}', "type: expected one of"),
    ('{"type": "set", "ka": "abc"}', "ka: expected a number"),
    ('{"type": "set", "ka": -1}', "ka: expected a number in [0, 100]"),
    ('{"type": "set", "ka": NaN}', "not valid JSON"),
    ('{"type": "set", "ks": true}', "ks: expected a number"),
    ('{"type": "set", "ka": 0.5, "colour": 1}', 'unknown field "colour"'),
    ('{"type": "set", "seq": -4, "ka": 0.5}', "seq: expected a whole number"),
    ('{"type": "set", "seq": "x"}', "seq: expected a whole number"),
    ('{"type": "set", "ambient": [1, 2]}', "ambient: expected a list of 3 numbers"),
    ('{"type": "set", "background": [2, 0, 0]}', "background[0]: expected a number in [0, 1]"),
    ('{"type": "set", "lights": [{"position": [1, 2]}]}', "lights[0].position: expected a list of 3"),
    ('{"type": "set", "lights": [{"intensity": [1, 1, 1]}]}', 'lights[0]: missing "position"'),
    ('{"type": "set", "lights": {"position": [1, 2, 3]}}', "lights: expected a list"),
    (
        '{"type": "set", "lights": [' + ",".join(['{"position": [0, 0, 1]}'] * 17) + "]}",
        "lights: expected a list of at most 16",
    ),
    (
        '{"type": "set", "camera": {"eye": [0, 0, 1], "target": [0, 0, 1], "up": [0, 1, 0]}}',
        "eye, target: expected two different points",
    ),
    ('{"type": "set", "camera": {"eye": [0, 0, 1]}}', "camera: missing target, up"),
    ('{"type": "set", "shading": "toon"}', "shading: expected one of"),
    ('{"type": "set", "uniforms": {"u_mvp": 1}}', "uniforms.u_mvp: a built-in uniform"),
    ('{"type": "set", "uniforms": {"1bad": 1}}', "is not a GLSL identifier"),
    ('{"type": "set", "uniforms": {"u_x": "red"}}', "uniforms.u_x: expected a number, a boolean"),
    ('{"type": "source", "file": "../../etc/passwd", "text": "x"}', "file: expected a shader file name"),
    ('{"type": "source", "file": "nope.frag", "text": "x"}', "'nope.frag' is not one of this session"),
    ('{"type": "source", "file": "phong.frag"}', "text: expected the shader source"),
    ('{"type": "source", "file": "phong.frag", "text": "a\\u0000b"}', "NUL"),
    ("[" * 100000 + "]" * 100000, "not valid JSON"),
]


def test_malformed_messages_get_an_error_reply_and_the_server_lives_on(page):
    page.frame()
    for raw, expected in BAD_MESSAGES:
        page.send_raw(raw)
        reply = page.expect("error")
        assert expected in reply["message"], (raw[:80], reply)
    page.send_raw(b"\x00\x01binary")
    assert "binary" in page.expect("error")["message"]
    # The error reply names the message it answers when the message had a valid seq.
    page.send_raw('{"type": "set", "seq": 77, "kd": "much"}')
    assert page.expect("error")["seq"] == 77
    # Alive, and the refused messages changed nothing: the next frame is the valid change's.
    assert page.quiet_until_pong() == []
    seq = page.send(type="set", ka=0.5)
    header, _ = page.frame(seq=seq)
    assert header["seq"] == seq


def test_a_shader_source_over_the_size_limit_is_refused(server, page):
    page.frame()
    text = "// " + "x" * MAX_SOURCE_BYTES + "\n"
    page.send(type="source", file="phong.frag", text=text)
    reply = page.expect("error")
    assert f"the limit is {MAX_SOURCE_BYTES}" in reply["message"]
    page.send_raw(json.dumps({"type": "source", "file": "phong.frag", "text": "y" * (4 * MAX_SOURCE_BYTES)}))
    reply = page.expect("error")
    assert "message too large" in reply["message"] and str(MAX_MESSAGE_BYTES) in reply["message"]
    assert page.quiet_until_pong() == []
    other = Page(server)  # a new page sees the sources unchanged
    try:
        assert other.init["sources"]["phong.frag"] == page.init["sources"]["phong.frag"]
    finally:
        other.close()


def _break(text: str, after: str, line: str):
    """`text` with `line` inserted after the first line containing `after`; its line number."""
    lines = text.split("\n")
    at = next(i for i, line in enumerate(lines) if after in line) + 1
    lines.insert(at, line)
    return "\n".join(lines), at + 1


def test_a_compile_error_names_file_and_line_and_the_good_program_stays_active(page):
    _, good = page.frame()
    frag = page.init["sources"]["phong.frag"]
    broken, line = _break(frag, "void main()", "    this is not glsl;")
    seq = page.send(type="source", file="phong.frag", text=broken)
    err = page.expect("shader_error", seq=seq)
    assert err["file"] == "phong.frag" and err["line"] == line, err
    assert err["text"].startswith(f"phong.frag:{line}: ")
    assert "glphong-tweak-" not in err["text"]  # the session folder is not the page's business
    assert page.quiet_until_pong() == []  # no new image for a source that does not compile
    # Sliders still render, with the last good program.
    seq = page.send(type="set", ka=0.9)
    header, image = page.frame(seq=seq)
    assert image.mean() > good.mean()
    # An error in the include is reported against the include.
    page.send(type="source", file="phong.frag", text=frag)
    lighting = page.init["sources"]["lighting.glsl"]
    bad_lighting, line = _break(lighting, "vec3 total =", "    total += undefined_thing;")
    seq = page.send(type="source", file="lighting.glsl", text=bad_lighting)
    err = page.expect("shader_error", seq=seq)
    assert (err["file"], err["line"]) == ("lighting.glsl", line), err
    # Fixing both compiles and gives a new image.
    page.send(type="source", file="lighting.glsl", text=lighting)
    fixed = frag.replace(
        "f_color = vec4(phong_lighting(v_position, v_normal, v_color), 1.0);",
        "f_color = vec4(0.5 * phong_lighting(v_position, v_normal, v_color), 1.0);",
    )
    assert fixed != frag
    seq = page.send(type="source", file="phong.frag", text=fixed)
    page.expect("compiled", seq=seq)
    _, darker = page.frame(seq=seq)
    assert darker.mean() < image.mean() - 0.02


def test_uniforms_declared_in_glsl_are_found_and_set(page):
    _, plain = page.frame()
    frag = page.init["sources"]["phong.frag"]
    text = frag.replace(
        "out vec4 f_color;",
        "out vec4 f_color;\nuniform float u_warp;\n"
        "uniform vec3 u_tint = vec3(1.0, 1.0, 1.0);\nuniform bool u_flip;\n"
        "uniform int u_steps;\nuniform float u_unused;\nuniform vec2 u_pair;",
    )
    text = text.replace(
        "f_color = vec4(phong_lighting(v_position, v_normal, v_color), 1.0);",
        "vec3 c = phong_lighting(v_position, v_normal, v_color) * u_tint * (1.0 - u_warp);\n"
        "    if (u_flip) c = vec3(1.0) - c;\n"
        "    f_color = vec4(c + (float(u_steps) + vec3(u_pair, 0.0)) * 1e-4, 1.0);",
    )
    seq = page.send(type="source", file="phong.frag", text=text)
    compiled = page.expect("compiled", seq=seq)
    found = {u["name"]: u for u in compiled["uniforms"]}
    assert set(found) == {"u_warp", "u_tint", "u_flip", "u_steps", "u_pair"}
    assert found["u_warp"]["type"] == "float" and found["u_warp"]["supported"]
    assert found["u_tint"]["type"] == "vec3" and found["u_tint"]["default"] == [1.0, 1.0, 1.0]
    assert found["u_flip"]["type"] == "bool" and found["u_steps"]["type"] == "int"
    assert found["u_pair"]["type"] == "vec2" and not found["u_pair"]["supported"]
    assert compiled["unused"] == ["u_unused"]
    _, same = page.frame(seq=seq)
    assert np.abs(same - plain).mean() < 1 / 255
    seq = page.send(type="set", uniforms={"u_warp": 0.5})
    _, half = page.frame(seq=seq)
    mask = np.abs(plain - plain[0, 0]).sum(2) > 0.1  # the object, not the background
    ratio = half[mask].mean() / plain[mask].mean()
    assert 0.4 < ratio < 0.6, ratio
    seq = page.send(type="set", uniforms={"u_warp": 0.0, "u_tint": [1.0, 0.0, 0.0]})
    _, red = page.frame(seq=seq)
    # Red only (edge pixels excepted: JPEG mixes them with the grey background).
    assert np.percentile(red[mask][:, 1:], 75) < 0.05 < 0.15 < plain[mask][:, 1:].mean()
    assert red[mask][:, 0].mean() > 0.2


def test_the_uniform_values_kept_are_bounded(server, page):
    from glphong.tweak.protocol import MAX_UNIFORMS

    page.frame()
    frag = page.init["sources"]["phong.frag"]
    text = frag.replace("out vec4 f_color;", "out vec4 f_color;\nuniform float u_warp;").replace(
        "f_color = vec4(phong_lighting(v_position, v_normal, v_color), 1.0);",
        "f_color = vec4(phong_lighting(v_position, v_normal, v_color) * (1.0 - u_warp), 1.0);",
    )
    page.expect("compiled", seq=page.send(type="source", file="phong.frag", text=text))
    page.send(type="set", uniforms={"u_warp": 0.5})
    for batch in range(4):  # names no program declares: four messages of the most one may hold
        seq = page.send(type="set", uniforms={f"u_junk_{batch}_{i}": float(i) for i in range(MAX_UNIFORMS)})
    page.frame(seq=seq)
    kept = server.session.snapshot()[3]
    assert len(kept) == 1 + MAX_UNIFORMS, len(kept)
    assert kept["u_warp"] == 0.5  # the program's own uniform is never dropped
    assert {f"u_junk_3_{i}" for i in range(MAX_UNIFORMS)} <= set(kept)  # the others set last


def test_a_burst_of_changes_renders_the_latest_state_not_a_queue(gpu_renderer):
    from glphong.tweak.server import serve

    # A large image makes each frame slow enough for a burst to arrive during one.
    with serve(small_scene(1600, 1600), backend=gpu_renderer.backend) as server:
        page = Page(server)
        try:
            page.frame(timeout=30)
            last = None
            for i in range(40):
                last = page.send(type="set", ka=0.01 * i)
            frames = []
            while True:
                header, data = page.expect("frame", timeout=30)
                if header["seq"] is not None:  # not the frames of the page's arrival
                    frames.append(header["seq"])
                if header["seq"] == last:
                    break
            assert len(frames) <= 8, frames  # coalesced: a few frames, not one per change
            assert frames == sorted(frames)
            assert page.quiet_until_pong() == []  # and nothing stale arrives after the latest
        finally:
            page.close()


class Fatal(BaseException):
    """Not an Exception: what no per-frame handler catches."""


def flaky_render(monkeypatch, error, times=1):
    """RenderWorker.render raises `error` on its first `times` calls, then renders."""
    import glphong.tweak.worker

    real = glphong.tweak.worker.RenderWorker.render
    calls = []

    def render(self, *args, **kw):
        calls.append(1)
        if len(calls) <= times:
            raise error
        return real(self, *args, **kw)

    monkeypatch.setattr(glphong.tweak.worker.RenderWorker, "render", render)


def test_a_frame_that_fails_for_any_reason_fails_its_request_and_the_next_renders(gpu_renderer, monkeypatch):
    from glphong.tweak.session import TweakSession

    flaky_render(monkeypatch, RuntimeError("boom, as a moderngl.Error would"))
    session = TweakSession(small_scene(32, 32), backend=gpu_renderer.backend)
    events = []
    session.connect(lambda event, payload: events.append(event))
    first = session.request_image("png")  # the first frame takes it, and fails
    try:
        session.start()
        with pytest.raises(glphong.GlphongError, match=r"the frame failed \(RuntimeError: boom"):
            first.result(timeout=10)
        assert any(e["type"] == "error" and "boom" in e["message"] for e in events), events
        assert decode(session.request_image("png").result(timeout=10)).shape == (32, 32, 3)
    finally:
        session.close()


@pytest.mark.filterwarnings("ignore::pytest.PytestUnhandledThreadExceptionWarning")
def test_requests_to_a_session_whose_render_thread_died_fail_at_once(gpu_renderer, monkeypatch):
    from glphong.tweak.session import TweakSession

    flaky_render(monkeypatch, Fatal("the thread ends here"))
    session = TweakSession(small_scene(32, 32), backend=gpu_renderer.backend)
    first = session.request_image("png")
    try:
        session.start()
        with pytest.raises(glphong.GlphongError, match=r"render thread stopped \(Fatal: the thread"):
            first.result(timeout=10)
        later = session.request_image("jpeg")
        assert later.done()  # not queued for a thread that is gone
        with pytest.raises(glphong.GlphongError, match="render thread stopped"):
            later.result(timeout=0)
    finally:
        session.close()


# -- HTTP --------------------------------------------------------------------------------------------


def raw_get(server, target: str, host: str = "127.0.0.1", token: bool = True) -> tuple:
    """(status, headers text, body) of a GET with the request target sent exactly as given
    (with the server's token cookie unless `token` is False)."""
    cookie = f"Cookie: {server.cookie}={server.token}\r\n" if token and server.token else ""
    with socket.create_connection(("127.0.0.1", server.port), timeout=10) as sock:
        sock.sendall(
            f"GET {target} HTTP/1.1\r\nHost: {host}\r\n{cookie}Connection: close\r\n\r\n".encode("latin-1")
        )
        data = b""
        while True:
            chunk = sock.recv(65536)
            if not chunk:
                break
            data += chunk
    head, _, body = data.partition(b"\r\n\r\n")
    status = int(head.split(b" ", 2)[1])
    return status, head.decode("latin-1"), body


TRAVERSALS = [
    "/../../etc/passwd",
    "/static/../../etc/passwd",
    "/static/..%2F..%2Fetc%2Fpasswd",
    "/static/%2e%2e/%2e%2e/etc/passwd",
    "/%2e%2e/%2e%2e/etc/passwd",
    "/static/%2e%2e%2f%2e%2e%2fetc%2fpasswd",
    "/static/%252e%252e%252fetc%252fpasswd",
    "/static/....//....//etc/passwd",
    "/static//etc/passwd",
    "/static/%2Fetc%2Fpasswd",
    "/static/..%5c..%5cetc%5cpasswd",
    "/static/..\\..\\server.py",
    "/static/../server.py",
    "/static/%2e%2e/server.py",
    "/static/..%2fsession.py",
    "//etc/passwd",
    "/etc/passwd",
    "/static/app.js%00.html",
    "/static/.%2e/.%2e/etc/passwd",
    "/static/%c0%ae%c0%ae/etc/passwd",
    "/index.html/../../etc/passwd",
    "/static/",
    "/static",
    "/export.zip/../../etc/passwd",
]


@pytest.mark.parametrize("target", TRAVERSALS)
def test_paths_outside_the_page_files_are_never_served(server, target):
    status, head, body = raw_get(server, target)
    assert status in (400, 404), (target, status)
    assert b"root:" not in body and b"import " not in body and b"def " not in body


def test_the_page_files_are_served_with_their_types(server):
    status, head, body = raw_get(server, "/")
    assert status == 200 and b'src="/static/editor.js"' in body and "text/html" in head
    assert "content-security-policy: default-src 'self'" in head.lower()
    status, head, body = raw_get(server, "/static/app.js")
    assert status == 200 and "text/javascript" in head and b"WebSocket" in body
    status, head, _ = raw_get(server, "/static/style.css")
    assert status == 200 and "text/css" in head
    status, head, body = raw_get(server, "/static/editor.js")  # CodeMirror, bundled: no network
    assert status == 200 and "text/javascript" in head and b"GlphongEditor" in body
    status, head, body = raw_get(server, "/static/editor.LICENSE.txt")
    assert status == 200 and "text/plain" in head and b"@codemirror/view" in body and b"MIT" in body


def test_other_hosts_and_origins_are_refused(server):
    status, _, _ = raw_get(server, "/", host="evil.example")
    assert status == 400  # DNS rebinding: the page answers only to its own names
    with pytest.raises(Exception) as info:
        Page(server, origin="http://evil.example")
    assert "403" in str(info.value) or "1008" in str(info.value)


def test_snapshot_is_a_png_of_the_current_state(server, page):
    import httpx

    seq = page.send(type="set", background=[0.0, 0.0, 1.0])
    page.frame(seq=seq)
    r = httpx.get(f"http://127.0.0.1:{server.port}/snapshot.png?token={server.token}", timeout=20)
    assert r.status_code == 200 and r.headers["content-type"] == "image/png"
    assert r.content[:8] == b"\x89PNG\r\n\x1a\n"
    image = decode(r.content)
    assert image.shape == (SIZE, SIZE, 3) and tuple(image[0, 0]) == (0.0, 0.0, 1.0)


def test_export_is_a_toml_scene_that_load_scene_reads_with_the_edited_shaders(server, page, tmp_path):
    import httpx

    page.frame()
    frag = page.init["sources"]["phong.frag"]
    text = frag.replace("out vec4 f_color;", "out vec4 f_color;\nuniform float u_warp;").replace(
        "f_color = vec4(phong_lighting(v_position, v_normal, v_color), 1.0);",
        "f_color = vec4(phong_lighting(v_position, v_normal, v_color) * (1.0 - u_warp), 1.0);",
    )
    page.send(type="source", file="phong.frag", text=text)
    seq = page.send(
        type="set",
        uniforms={"u_warp": 0.25},
        ka=0.3,
        shininess=12.0,
        lights=[{"position": [3, 4, 12], "intensity": [0.9, 0.8, 0.7]}],
    )
    page.frame(seq=seq)
    png = httpx.get(f"http://127.0.0.1:{server.port}/snapshot.png?token={server.token}", timeout=20).content
    r = httpx.get(f"http://127.0.0.1:{server.port}/export.zip?token={server.token}", timeout=20)
    assert r.status_code == 200
    zipfile.ZipFile(io.BytesIO(r.content)).extractall(tmp_path)
    assert (tmp_path / "shaders" / "lighting.glsl").is_file()
    exported = (tmp_path / "shaders" / "phong.frag").read_text()
    assert "uniform float u_warp = 0.25;" in exported
    scene = glphong.load_scene(tmp_path / "scene.toml")
    assert scene.material.ka == 0.3 and scene.material.shininess == 12.0
    assert len(scene.lights) == 1 and np.allclose(scene.lights[0].intensity, [0.9, 0.8, 0.7])
    assert (scene.camera.width, scene.camera.height) == (SIZE, SIZE)
    with glphong.Renderer(shader_dir=tmp_path / "shaders") as r:
        again = r.render(scene, "phong")
    diff = glphong.compare(again, decode(png))
    assert diff.frac_over(2 / 255) < 0.005, diff.summary()  # the mesh colours went through 8-bit PLY


def test_the_png_of_the_session_is_glphong_io_png():
    from glphong.tweak.worker import encode

    rng = np.random.default_rng(5)
    image = rng.random((7, 9, 3)).astype(np.float32)
    pixels = glphong.images.to_uint8(image)
    assert encode(pixels, "png") == glphong.images.encode_png(pixels)
    # The same checks and conversions: float images in [0, 1] are quantised as save_png does.
    assert np.array_equal(np.rint(decode(encode(image, "png")) * 255), pixels)
    with pytest.raises(glphong.InvalidValueError, match=r"image: expected values in \[0, 1\]"):
        encode(image + 1, "png")


def test_import_glphong_does_not_load_the_server_stack():
    code = (
        "import sys, glphong, glphong.cli; glphong.cli.build_parser(); "
        "print(sorted(m for m in ('starlette', 'uvicorn', 'websockets') if m in sys.modules))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60, cwd=ROOT)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "[]"


def test_a_broken_starting_folder_is_reported_at_once_and_a_fix_renders(tmp_path, gpu_renderer):
    from glphong.gpu.programs import builtin_shader_dir
    from glphong.tweak.server import serve

    frag = (builtin_shader_dir() / "phong.frag").read_text()
    (tmp_path / "phong.frag").write_text(frag.replace("void main() {", "void main() {\n    nope();"))
    with serve(small_scene(), backend=gpu_renderer.backend, shader_dir=tmp_path) as server:
        deadline = time.monotonic() + 15
        while server.session.init_message()["error"] is None and time.monotonic() < deadline:
            time.sleep(0.02)
        page = Page(server)
        try:
            err = page.init["error"]
            assert (err["file"], err["line"]) == ("phong.frag", frag.split("\n").index("void main() {") + 2)
            assert page.init["sources"]["phong.frag"] != frag  # the page edits the folder's files
            seq = page.send(type="source", file="phong.frag", text=frag)
            page.expect("compiled", seq=seq)
            page.frame(seq=seq)
        finally:
            page.close()
    assert (tmp_path / "phong.frag").read_text() != frag  # the user's own folder is never written


def test_a_binary_file_in_the_starting_folder_is_an_error_naming_it(tmp_path):
    from glphong.tweak.session import TweakSession

    (tmp_path / "phong.frag").write_bytes(b"\x89PNG\r\n\x1a\n\xff\xfe binary")
    with pytest.raises(glphong.GlphongError, match=r"phong\.frag: not a text file in UTF-8"):
        TweakSession(small_scene(), shader_dir=tmp_path)


def start_tweak(tmp_path, *args):
    """`glphong tweak` as a subprocess with its own temporary folder: (process, first line)."""
    tmp = tmp_path / "tmp"
    tmp.mkdir(exist_ok=True)
    proc = subprocess.Popen(
        [sys.executable, "-m", "glphong", "tweak", "--no-browser", "--port", "0", "--size", "64x48", *args],
        cwd=tmp_path,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        env=dict(os.environ, TMPDIR=str(tmp)),
    )
    return proc, proc.stdout.readline().strip()


def stop_within(proc, sig, seconds: float) -> float:
    """Send `sig`; the seconds until the process ended (killed past `seconds` * 10)."""
    start = time.monotonic()
    proc.send_signal(sig)
    try:
        proc.wait(timeout=seconds * 10)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait(timeout=10)
    return time.monotonic() - start


@pytest.mark.parametrize("sig", ["SIGINT", "SIGTERM"])
def test_the_tweak_command_prints_its_url_with_a_token_first_and_stops_at_once(tmp_path, sig):
    import re
    import signal

    import httpx

    proc, line = start_tweak(tmp_path)
    try:
        m = re.fullmatch(r"http://127\.0\.0\.1:(\d+)/\?token=([0-9a-f]{32,})", line)
        assert m, line  # the first line is the URL, token and all
        port, token = m.groups()
        base = f"http://127.0.0.1:{port}/"
        assert httpx.get(base, timeout=10).status_code == 403  # no token, no page
        assert httpx.get(base + "snapshot.png", timeout=10).status_code == 403
        assert httpx.get(base + "?token=" + "0" * len(token), timeout=10).status_code == 403
        r = httpx.get(line, timeout=10)
        assert r.status_code == 200 and "glphong tweak" in r.text
        assert f"glphong-tweak-token-{port}={token}" in r.headers["set-cookie"]
        assert "HttpOnly" in r.headers["set-cookie"] and "SameSite=Strict" in r.headers["set-cookie"]
        png = httpx.get(base + "snapshot.png", cookies={f"glphong-tweak-token-{port}": token}, timeout=20)
        assert decode(png.content).shape == (48, 64, 3)
        assert len(list((tmp_path / "tmp").glob("glphong-tweak-*"))) == 1  # the session folder
        # An open page (a WebSocket) does not hold the shutdown up.
        with websockets_sync.connect(f"ws://127.0.0.1:{port}/ws?token={token}", max_size=None) as ws:
            assert json.loads(ws.recv(timeout=15))["type"] == "init"
            took = stop_within(proc, getattr(signal, sig), 1.0)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait(timeout=10)
    assert took < 1.0, (took, proc.stdout.read())
    assert proc.returncode in (0, 130, -2), proc.stdout.read()
    assert list((tmp_path / "tmp").iterdir()) == []  # no session folder left, no log


def test_the_tweak_command_without_a_token_lets_anyone_in(tmp_path):
    import signal

    import httpx

    proc, line = start_tweak(tmp_path, "--no-token")
    try:
        assert line.startswith("http://127.0.0.1:") and "token" not in line, line
        assert httpx.get(line, timeout=10).status_code == 200
    finally:
        stop_within(proc, signal.SIGINT, 1.0)


def test_the_export_keeps_a_pinhole_camera_and_a_custom_mode(tmp_path):
    from glphong.tweak.export import export_folder

    scene = small_scene(120, 80)
    cam = glphong.Camera.pinhole((0, 1, 15), (0, 0, 0), (0, 1, 0), 70, 15, 10, 120, 80, near=0.5, far=40)
    scene = dataclasses.replace(scene, camera=cam, ambient=(0.1, 0.2, 0.3), background=(0.0, 0.5, 1.0))
    path = export_folder(
        tmp_path, scene, "toon", {"toon.frag": "uniform vec3 u_ink;\n"}, {"u_ink": (0.1, 0.2, 0.3)}
    )
    assert 'shading = "toon"' in path.read_text() and "--shading" not in path.read_text()
    assert (tmp_path / "shaders" / "toon.frag").read_text() == "uniform vec3 u_ink = vec3(0.1, 0.2, 0.3);\n"
    back = glphong.load_scene(path)
    for name in ("eye", "target", "up"):
        assert np.allclose(getattr(back.camera, name), getattr(cam, name))
    assert back.camera.fov_x == pytest.approx(cam.fov_x) and back.camera.fov_y == pytest.approx(cam.fov_y)
    assert (back.camera.near, back.camera.far) == (0.5, 40.0)
    assert (back.camera.width, back.camera.height) == (120, 80)
    assert np.allclose(back.ambient, scene.ambient) and np.allclose(back.background, scene.background)
    assert np.array_equal(back.mesh.faces, scene.mesh.faces)
    assert np.allclose(back.mesh.vertices, scene.mesh.vertices)
    assert np.abs(back.mesh.colors - scene.mesh.colors).max() <= 0.5 / 255 + 1e-9


TOON_FRAG = """#version 330 core
#include "lighting.glsl"

in vec3 v_position;
in vec3 v_normal;
in vec3 v_color;
uniform vec3 u_ink = vec3(1.0);

out vec4 f_color;

void main() {
    vec3 c = phong_lighting(v_position, v_normal, v_color);
    f_color = vec4(mix(c, vec3(dot(c, vec3(1.0 / 3.0))), 0.5) * u_ink, 1.0);
}
"""


def test_the_exported_custom_mode_renders_from_the_command_line_as_the_page_showed(tmp_path, gpu_renderer):
    import shlex

    from glphong.gpu.programs import builtin_shader_dir
    from glphong.tweak.export import export_folder
    from glphong.tweak.session import TweakSession

    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "toon.vert").write_text((builtin_shader_dir() / "phong.vert").read_text())
    (mine / "toon.frag").write_text(TOON_FRAG)
    cam = glphong.Camera.pinhole((0, 1, 15), (0, 0, 0), (0, 1, 0), 70, 15, 10, 120, 80, near=0.5, far=40)
    scene = dataclasses.replace(small_scene(), camera=cam, background=(0.0, 0.5, 1.0))
    with TweakSession(scene, "toon", backend=gpu_renderer.backend, shader_dir=mine) as session:
        session.handle(
            1,
            {
                "type": "set",
                "uniforms": {"u_ink": (1.0, 0.6, 0.3)},
                "ka": 0.3,
                "lights": [{"position": (3, 4, 12), "intensity": (0.9, 0.8, 0.7)}],
            },
        )
        page = decode(session.request_image("png").result(timeout=20))
        scene_path = export_folder(tmp_path / "export", *session.snapshot())
    # The command the exported scene file gives, run as written (on the page's backend).
    comment = next(line for line in scene_path.read_text().splitlines() if "glphong render" in line)
    command = shlex.split(comment.split("glphong", 1)[1])
    assert command[:4] == ["render", "scene.toml", "--shaders", "shaders"] and "--shading" not in command
    result = subprocess.run(
        [sys.executable, "-m", "glphong", *command, "--backend", gpu_renderer.backend],
        cwd=scene_path.parent,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert result.returncode == 0, result.stderr
    out = scene_path.parent / command[command.index("-o") + 1]
    from PIL import Image

    again = np.asarray(Image.open(out).convert("RGB"), dtype=np.float32) / 255
    tinted = np.abs(page - page[0, 0]).sum(2) > 0.1  # the object
    assert tinted.mean() > 0.05 and page[tinted][:, 2].mean() < 0.5 * page[tinted][:, 0].mean()
    diff = glphong.compare(again, page)
    # Within 2/255 but for a few pixels: the mesh colours went through 8-bit PLY, and the page
    # draws with the general (unspecialised) exponent.
    assert diff.frac_over(2 / 255) < 0.01, diff.summary()


def test_an_export_without_lights_reloads_without_lights(tmp_path):
    from glphong.tweak.export import export_folder

    scene = dataclasses.replace(small_scene(40, 30), lights=())
    path = export_folder(tmp_path, scene, "phong", {}, {})
    back = glphong.load_scene(path)
    assert back.lights == () and back.material == scene.material
    # One light stays one light (no default rig added to it either).
    lit = dataclasses.replace(scene, lights=(glphong.PointLight((1, 2, 3), (0.5, 0.5, 0.5)),))
    assert len(glphong.load_scene(export_folder(tmp_path / "lit", lit, "phong", {}, {})).lights) == 1


def test_a_session_without_opengl_says_why(tmp_path, monkeypatch):
    from glphong.tweak.session import TweakSession

    # The renderer process finds no GL: every backend refuses there (see refuse_gl.py).
    (tmp_path / "sitecustomize.py").write_text(REFUSE_GL)
    monkeypatch.setenv("PYTHONPATH", f"{tmp_path}{os.pathsep}{os.environ.get('PYTHONPATH', '')}")
    session = TweakSession(small_scene(32, 32))
    with pytest.raises(glphong.BackendUnavailable, match=r"^tweak: .*osmesa: refused by the test"):
        session.start()
    assert not session.folder.exists()


#: Loaded by every Python started with it on its path: no OpenGL backend starts there.
REFUSE_GL = """
import glphong.renderer
from glphong.errors import BackendUnavailable


def _refuse(self, name):
    raise BackendUnavailable(name + ": refused by the test")


glphong.renderer.Renderer._open_gpu = _refuse
"""


def test_a_failed_export_leaves_nothing_behind(tmp_path, monkeypatch):
    import os
    import pathlib

    from glphong.tweak.export import export_folder

    scene = small_scene(24, 24)
    sources = {f"mode{i}.frag": f"// {i}\n" for i in range(5)}
    real = pathlib.Path.write_bytes
    calls = []

    def write_bytes(self, data):
        calls.append(self)
        if len(calls) == 5:
            raise OSError(28, "No space left on device")
        return real(self, data)

    monkeypatch.setattr(pathlib.Path, "write_bytes", write_bytes)
    with pytest.raises(glphong.GlphongError, match="cannot export the scene: No space left"):
        export_folder(tmp_path / "new" / "export", scene, "phong", sources, {})
    assert len(calls) == 5 and list(tmp_path.iterdir()) == []
    (tmp_path / "old").mkdir()
    (tmp_path / "old" / "scene.toml").write_text("# mine")
    calls.clear()
    with pytest.raises(glphong.GlphongError, match="cannot export the scene"):
        export_folder(tmp_path / "old", scene, "phong", sources, {})
    assert [p.name for p in tmp_path.iterdir()] == ["old"]
    assert [p.name for p in (tmp_path / "old").iterdir()] == ["scene.toml"]
    assert (tmp_path / "old" / "scene.toml").read_text() == "# mine"
    monkeypatch.undo()
    path = export_folder(tmp_path / "new" / "export", scene, "phong", sources, {})
    assert glphong.load_scene(path).camera.width == 24
    umask = os.umask(0)
    os.umask(umask)
    assert (path.parent.stat().st_mode & 0o777) == 0o777 & ~umask  # an ordinary folder
    assert sorted(p.name for p in (path.parent / "shaders").iterdir()) == sorted(sources)


# -- a shader cannot hurt the server (issue 14) ------------------------------------------------------

PHONG_LINE = "f_color = vec4(phong_lighting(v_position, v_normal, v_color), 1.0);"
HALF_LINE = "f_color = vec4(0.5 * phong_lighting(v_position, v_normal, v_color), 1.0);"
#: Shaders that, run inside the server, grew it until LLVM aborted, froze it for 41 s, made
#: 13 s frames, compiled for minutes. Sizes such that the limits below stop each in seconds.
HEAVY = {
    "huge_array": ("float a[100000000]; a[int(gl_FragCoord.x)] = 1.0; f_color = vec4(a[3]);", "memory"),
    # Slow to compile and large: whichever limit it meets first.
    "big_array": ("float a[1000000]; a[int(gl_FragCoord.x) + 1] = 1.0; f_color = vec4(a[3]);", "time memory"),
    # (llvmpipe bounds each loop's iterations: nested loops, and a large image, make it slow.)
    "slow_loop": (
        "float s = 0.0; for (int i = 0; i < 1000; i++) for (int j = 0; j < 1000; j++) "
        "for (int k = 0; k < 1000; k++) s += sin(float(i * j + k) * gl_FragCoord.x); "
        "f_color = vec4(s);",
        "time",
    ),
    "constant_array": (
        "const float k[12000] = float[]("
        + ", ".join(f"{i % 97}.5" for i in range(12000))
        + "); f_color = vec4(k[int(gl_FragCoord.x)]);",
        "time",
    ),
}
LIMITS = {"frame_timeout": 2.0, "memory_limit": 512 * 1024**2}


@pytest.fixture
def limited(gpu_renderer):
    from glphong.tweak.server import serve

    # 512x512: the slow shaders take many times the limit; a normal frame takes milliseconds.
    with serve(small_scene(512, 512), backend=gpu_renderer.backend, **LIMITS) as srv:
        yield srv


@pytest.mark.parametrize("name", sorted(HEAVY))
def test_a_heavy_shader_hits_a_limit_the_server_stays_responsive_and_recovers(limited, name):
    import httpx

    code, kind = HEAVY[name]
    page = Page(limited)
    try:
        _, good = page.frame()
        frag = page.init["sources"]["phong.frag"]
        heavy = frag.replace(PHONG_LINE, code)
        assert heavy != frag and len(heavy.encode()) < MAX_SOURCE_BYTES
        start = time.monotonic()
        seq = page.send(type="source", file="phong.frag", text=heavy)
        # While the renderer works on it, the server answers at once.
        time.sleep(0.3)
        t = time.monotonic()
        r = httpx.get(limited.url, timeout=5)
        assert r.status_code == 200 and time.monotonic() - t < 1.0
        early = [m for m in page.quiet_until_pong() if m.get("type") == "shader_error"]
        err = early[0] if early else page.expect("shader_error", seq=seq, timeout=30)
        took = time.monotonic() - start
        assert err["limit"] in kind.split(), err
        flag = {"time": "--frame-timeout", "memory": "--memory-limit"}[err["limit"]]
        words = {"time": "2 s time limit", "memory": "512 MB memory limit"}[err["limit"]]
        assert words in err["text"] and flag in err["text"], err["text"]
        assert took < 20, took
        # Recovered: a slider renders at once with the last good program, as before.
        seq = page.send(type="set", ka=0.9)
        header, image = page.frame(seq=seq, timeout=15)
        assert image.mean() > good.mean() and header["render_ms"] < 1000
        # The program that overran is not good: not exported, and not tried again.
        assert limited.session.snapshot()[2]["phong.frag"] == frag
        seq = page.send(type="set", lights=[{"position": [0, 0, 30], "intensity": [1, 1, 1]}] * 3)
        page.frame(seq=seq, timeout=15)
    finally:
        page.close()


def test_a_program_that_compiled_but_overran_its_frame_is_never_last_good(limited):
    page = Page(limited)
    try:
        page.frame()
        frag = page.init["sources"]["phong.frag"]
        half = frag.replace(PHONG_LINE, HALF_LINE)
        seq = page.send(type="source", file="phong.frag", text=half)
        page.expect("compiled", seq=seq)
        _, halved = page.frame(seq=seq)
        slow = frag.replace(PHONG_LINE, HEAVY["slow_loop"][0])
        seq = page.send(type="source", file="phong.frag", text=slow)
        err = page.expect("shader_error", seq=seq, timeout=30)
        assert err["limit"] == "time"
        assert limited.session.good_sources("phong")["phong.frag"] == half
        # The same text again is refused at once, without another 2 s.
        page.send(type="source", file="phong.frag", text=half)
        t = time.monotonic()
        seq = page.send(type="source", file="phong.frag", text=slow)
        err = page.expect("shader_error", seq=seq, timeout=30)
        assert err["limit"] == "time" and time.monotonic() - t < 1.5
        seq = page.send(type="set", ka=0.2)
        _, again = page.frame(seq=seq)
        mask = np.abs(halved - halved[0, 0]).sum(2) > 0.1
        assert abs(again[mask].mean() - halved[mask].mean()) < 0.1  # still the halved program
    finally:
        page.close()


def test_the_renderer_runs_in_another_process_with_its_address_space_capped(limited):
    import resource  # noqa: F401  (the cap is set with it, in the child)

    worker = limited.session.worker
    pid = worker._proc.popen.pid
    assert pid != os.getpid()
    limits = Path(f"/proc/{pid}/limits").read_text()
    line = next(row for row in limits.splitlines() if row.startswith("Max address space"))
    soft = int(line.split()[3])
    status = Path(f"/proc/{pid}/status").read_text()
    size = int(next(row for row in status.splitlines() if row.startswith("VmSize")).split()[1]) * 1024
    assert size < soft <= size + LIMITS["memory_limit"] + 256 * 1024**2


# -- includes stay inside ------------------------------------------------------------------------------

INCLUDES = [
    '"/etc/passwd"',
    '"../../etc/hostname"',
    "</etc/os-release>",
    '"/proc/self/environ"',
    '"../../../../../../etc/passwd"',
    '"/nonexistent/secret.glsl"',
]


def test_an_include_outside_the_shader_folders_is_refused_and_reveals_nothing(page):
    page.frame()
    frag = page.init["sources"]["phong.frag"]
    texts = []
    for name in INCLUDES:
        text = frag.replace('#include "lighting.glsl"', f'#include "lighting.glsl"\n#include {name}')
        seq = page.send(type="source", file="phong.frag", text=text)
        err = page.expect("shader_error", seq=seq)
        line = text.split("\n").index(f"#include {name}") + 1
        written = name[1:-1]
        assert (
            err["text"] == f'phong.frag:{line}: #include "{written}" not found: an include names a '
            f"file inside the shader folders"
        ), err
        assert "root:" not in json.dumps(err) and "glphong-tweak-" not in json.dumps(err)
        texts.append(err["text"].replace(written, "NAME"))
    assert len(set(texts)) == 1  # a file that exists and one that does not read the same
    assert page.quiet_until_pong() == []  # and nothing was drawn


# -- two pages, one truth --------------------------------------------------------------------------------


def test_two_pages_see_every_change_the_other_makes(server):
    a, b = Page(server), Page(server)
    try:
        a.frame()
        b.frame()
        a.send(type="set", lights=[], ka=0.7)
        state = b.expect("state")["state"]
        assert state["lights"] == [] and state["ka"] == 0.7
        frag = a.init["sources"]["phong.frag"]
        edited = frag.replace(PHONG_LINE, HALF_LINE)
        a.send(type="source", file="phong.frag", text=edited)
        msg = b.expect("source")
        assert (msg["file"], msg["text"]) == ("phong.frag", edited)
        b.expect("compiled")  # the compile result goes to every page
        b.send(type="set", shading="gouraud")
        assert a.expect("state")["state"]["shading"] == "gouraud"
        c = Page(server)  # a page that arrives later starts from the same state
        try:
            assert c.init["state"]["lights"] == [] and c.init["state"]["shading"] == "gouraud"
            assert c.init["sources"]["phong.frag"] == edited
        finally:
            c.close()
    finally:
        a.close()
        b.close()


def test_the_messages_queued_for_a_page_that_never_reads_are_bounded():
    import asyncio

    from glphong.tweak.server import MAX_QUEUED, _Outbox

    async def fill():
        box = _Outbox()
        for i in range(5000):
            box.push({"type": "state", "state": {"ka": i}})
            box.push({"type": "source", "file": f"f{i % 3}.frag", "text": str(i)})
            box.push({"type": "error", "message": str(i)})
            box.push({"type": "frame", "frame": i}, b"jpeg")
        return box

    box = asyncio.run(fill())
    assert len(box.items) <= MAX_QUEUED
    kinds = [e["type"] for e, _ in box.items]
    assert kinds.count("frame") == 1 and kinds.count("state") == 1 and kinds.count("source") == 3
    assert [e for e, _ in box.items if e["type"] == "state"][0]["state"]["ka"] == 4999  # the newest


def test_a_flood_of_replies_to_a_page_that_never_reads_leaves_the_server_answering(server):
    import httpx

    page = Page(server)
    try:
        for _ in range(3000):
            page.send_raw('{"type": "set", "ka": "bad"}')
        r = httpx.get(server.url, timeout=5)
        assert r.status_code == 200
    finally:
        page.close()


# -- the token ------------------------------------------------------------------------------------------


def test_every_request_and_the_websocket_need_the_token(server):
    import httpx

    base = f"http://127.0.0.1:{server.port}/"
    for target in ("", "static/app.js", "snapshot.png", "export.zip", "static/style.css"):
        status, _, body = raw_get(server, "/" + target, token=False)
        assert status == 403 and b"token" in body, target
        assert raw_get(server, "/" + target)[0] == 200, target
    assert httpx.get(base + "?token=" + server.token, timeout=10).status_code == 200
    with pytest.raises(Exception) as info:
        websockets_sync.connect(f"ws://127.0.0.1:{server.port}/ws", open_timeout=10).__enter__()
    assert "403" in str(info.value)
    # The cookie set from the URL lets the page's WebSocket in without the query.
    with websockets_sync.connect(
        f"ws://127.0.0.1:{server.port}/ws",
        open_timeout=10,
        max_size=None,
        additional_headers={"Cookie": f"{server.cookie}={server.token}"},
    ) as ws:
        assert json.loads(ws.recv(timeout=15))["type"] == "init"


def test_no_token_lets_any_page_in(gpu_renderer):
    from glphong.tweak.server import serve

    with serve(small_scene(32, 32), backend=gpu_renderer.backend, token=None) as server:
        assert server.url.endswith("/") and "token" not in server.url
        assert raw_get(server, "/", token=False)[0] == 200


# -- modes and shaders from the page ---------------------------------------------------------------------


def test_each_mode_keeps_its_own_last_good_program(server, page, tmp_path):
    import httpx

    page.frame()
    frag = page.init["sources"]["phong.frag"]
    broken, _ = _break(frag, "void main()", "    this is not glsl;")
    seq = page.send(type="source", file="phong.frag", text=broken)
    page.expect("shader_error", seq=seq)
    seq = page.send(type="set", shading="gouraud")
    page.expect("compiled", seq=seq)  # gouraud does not read phong.frag: it compiles
    page.frame(seq=seq)
    assert server.session.good_sources("phong")["phong.frag"] == frag
    r = httpx.get(f"http://127.0.0.1:{server.port}/export.zip?token={server.token}", timeout=20)
    zipfile.ZipFile(io.BytesIO(r.content)).extractall(tmp_path)
    assert (tmp_path / "shaders" / "phong.frag").read_text() == frag  # not the broken text
    seq = page.send(type="set", shading="phong")
    err = page.expect("shader_error", seq=seq)  # the page's text is still the broken one
    assert err["file"] == "phong.frag"
    header, _ = page.frame(seq=seq)  # and phong draws with its own good program
    assert header["shading"] == "phong"


def test_a_new_mode_copies_a_mode_and_the_export_draws_it_without_being_told(server, page, tmp_path):
    import httpx

    _, plain = page.frame()
    seq = page.send(type="new_mode", name="toon", **{"from": "phong"})
    modes = page.expect("modes", seq=seq)
    assert "toon" in modes["shadings"]
    assert modes["files"]["toon"] == ["lighting.glsl", "toon.vert", "toon.frag"]
    assert modes["sources"]["toon.frag"] == page.init["sources"]["phong.frag"]
    state = page.expect("state", seq=seq)
    assert state["state"]["shading"] == "toon"
    toon = modes["sources"]["toon.frag"].replace(
        PHONG_LINE,
        "vec3 c = phong_lighting(v_position, v_normal, v_color);\n"
        "    f_color = vec4(floor(c * 3.0) / 3.0 * vec3(1.0, 0.5, 0.25), 1.0);",
    )
    seq = page.send(type="source", file="toon.frag", text=toon)
    page.expect("compiled", seq=seq)
    header, image = page.frame(seq=seq)
    assert header["shading"] == "toon"
    for bad, message in (
        ({"name": "toon", "from": "phong"}, "already a mode 'toon'"),
        ({"name": "x", "from": "nope"}, "from: expected one of"),
        ({"name": "../x", "from": "phong"}, "name: expected a mode name"),
    ):
        page.send(type="new_mode", **bad)
        assert message in page.expect("error")["message"]
    png = httpx.get(f"http://127.0.0.1:{server.port}/snapshot.png?token={server.token}", timeout=20).content
    r = httpx.get(f"http://127.0.0.1:{server.port}/export.zip?token={server.token}", timeout=20)
    zipfile.ZipFile(io.BytesIO(r.content)).extractall(tmp_path)
    assert 'shading = "toon"' in (tmp_path / "scene.toml").read_text()
    result = subprocess.run(
        [
            sys.executable,
            "-m",
            "glphong",
            "render",
            "scene.toml",
            "--shaders",
            "shaders",
            "-o",
            "out.png",
            "--backend",
            server.session.backend_name,
        ],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert result.returncode == 0, result.stderr
    assert " toon " in result.stdout
    from PIL import Image

    again = np.asarray(Image.open(tmp_path / "out.png").convert("RGB"), dtype=np.float32) / 255
    assert glphong.compare(again, decode(png)).frac_over(2 / 255) < 0.01


def test_u_time_u_resolution_and_u_mouse_are_set_and_u_time_plays(server, page):
    page.frame()
    plain = decode(server.session.request_image("png").result(timeout=20))
    frag = page.init["sources"]["phong.frag"]
    text = frag.replace(
        "out vec4 f_color;",
        "out vec4 f_color;\nuniform float u_time;\nuniform vec2 u_resolution;\nuniform vec2 u_mouse;",
    ).replace(
        PHONG_LINE,
        "vec2 uv = gl_FragCoord.xy / u_resolution;\n"
        "    float near_mouse = distance(gl_FragCoord.xy, u_mouse) < 20.0 ? 1.0 : 0.0;\n"
        "    f_color = vec4(uv.x, fract(u_time), near_mouse, 1.0);",
    )
    seq = page.send(type="source", file="phong.frag", text=text)
    compiled = page.expect("compiled", seq=seq)
    assert compiled["animated"] and compiled["uniforms"] == []  # no custom controls for these
    assert compiled["frame_uniforms"] == ["u_mouse", "u_resolution", "u_time"]
    _, first = page.frame(seq=seq)  # the program's first frame has them set already
    mask = np.any(plain != plain[0, 0], axis=2)  # the object: where the program runs
    left = mask.copy()
    left[:, SIZE // 3 :] = False
    assert np.median(first[..., 0][left]) < 0.4  # uv.x small on the left (not x / 0)
    rows, cols = np.nonzero(mask)
    i = int(np.argmin((rows - SIZE / 2) ** 2 + (cols - SIZE / 2) ** 2))
    r, c = int(rows[i]), int(cols[i])  # the object's pixel nearest the middle
    seq = page.send(type="set", mouse=[c + 0.5, SIZE - r - 0.5], time=0.25)
    page.frame(seq=seq)
    image = decode(server.session.request_image("png").result(timeout=20))  # exact, not JPEG
    inner = mask & (np.abs(np.arange(SIZE)[None, :] - c) > 30)  # away from the mouse and edges
    x = (np.arange(SIZE)[None, :] + 0.5) / SIZE * np.ones((SIZE, 1))
    assert np.abs(image[..., 0] - x)[inner].max() < 1.5 / 255  # u_resolution: uv.x
    assert np.abs(image[..., 1][inner] - 0.25).max() < 1.5 / 255  # u_time as set
    assert image[r, c, 2] == 1.0 and image[..., 2][inner].max() == 0.0  # u_mouse from the bottom left
    # Playing: frames come without any change, and u_time moves on.
    page.send(type="set", playing=True)
    times = []
    deadline = time.monotonic() + 10
    while len(times) < 5 and time.monotonic() < deadline:
        header, image = page.frame()
        times.append(float(image[r, c, 1]))
    assert len(times) == 5 and len(set(np.round(times, 2))) > 2, times
    page.frame(seq=page.send(type="set", playing=False))
    time.sleep(0.3)
    assert [m for m in page.quiet_until_pong() if m.get("type") == "frame"] == []


def test_every_compile_message_is_mapped_to_its_line_and_link_problems_are_warnings(page):
    page.frame()
    frag = page.init["sources"]["phong.frag"]
    lines = frag.split("\n")
    at = lines.index("void main() {") + 1
    broken = "\n".join(lines[:at] + ["    float a = nope_one;", "    float b = nope_two;"] + lines[at:])
    seq = page.send(type="source", file="phong.frag", text=broken)
    err = page.expect("shader_error", seq=seq)
    errors = [(d["file"], d["line"]) for d in err["diagnostics"] if d["severity"] == "error"]
    assert ("phong.frag", at + 1) in errors and ("phong.frag", at + 2) in errors, err["diagnostics"]
    # An input the vertex program never writes links, with a warning at its line.
    text = frag.replace("in vec3 v_normal;", "in vec3 v_normal;\nin vec3 v_extra;").replace(
        PHONG_LINE, "f_color = vec4(phong_lighting(v_position, v_normal, v_color) + 0.0 * v_extra, 1.0);"
    )
    seq = page.send(type="source", file="phong.frag", text=text)
    compiled = page.expect("compiled", seq=seq)
    line = text.split("\n").index("in vec3 v_extra;") + 1
    found = [(w["file"], w["line"], w["severity"]) for w in compiled["warnings"]]
    assert found == [("phong.frag", line, "warning")]
    assert "v_extra" in compiled["warnings"][0]["message"]
