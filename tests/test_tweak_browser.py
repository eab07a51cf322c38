"""The tweak page end to end in a real headless browser (Debian's chromium, driven by
Playwright; issues 5 and 14): sliders change the image, a broken line shows its error and line
while the last good image stays, a fix gives a new image, a declared uniform gets a slider; a
heavy shader leaves the page responsive and names the limit it hit; an include outside the
shader folders is refused; the token; two pages in sync; the editor (Tab/Shift+Tab, undo per
file across tabs, every message at its line); the page never scrolls; each mode's last good;
lights of each kind with their shadow switches and spot cones, and a material's maps, opacity
and alpha mode (issues 21 and 22)."""

from __future__ import annotations

import dataclasses
import io
import tempfile
from pathlib import Path

import numpy as np
import pytest

CHROMIUM = Path("/usr/bin/chromium")
if not CHROMIUM.is_file():
    pytest.skip(
        f"{CHROMIUM} is missing (apt-get install chromium); the browser tests need it "
        f"and never download a browser",
        allow_module_level=True,
    )
sync_api = pytest.importorskip(
    "playwright.sync_api", reason="playwright (its Python package) is not installed: pip install -e '.[test]'"
)
pytest.importorskip("starlette", reason="the tweak extra (starlette) is not installed")

from glphong.knot import default_scene  # noqa: E402  (after the skips: the extras are there)

from support.objects import spot_lit_floor, three_objects  # noqa: E402

#: The network is closed here: without these chromium floods refused connections.
CHROMIUM_FLAGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
]
SIZE = 256
TIMEOUT_MS = 15000


@pytest.fixture(scope="module")
def playwright():
    with sync_api.sync_playwright() as pw:  # one per process: they cannot nest
        yield pw


@pytest.fixture(scope="module")
def browser(playwright):
    with tempfile.TemporaryDirectory(prefix="glphong-chromium-") as profile:
        context = playwright.chromium.launch_persistent_context(
            profile,
            executable_path=str(CHROMIUM),
            headless=True,
            args=CHROMIUM_FLAGS,
            viewport={"width": 1400, "height": 860},
            accept_downloads=True,
            bypass_csp=True,
        )  # Playwright's own waits evaluate strings; the page itself does not
        yield context
        context.close()


@pytest.fixture
def server(gpu_renderer):  # gpu_renderer: skips where no OpenGL backend starts
    from glphong.tweak.server import serve

    scene = default_scene()
    scene = dataclasses.replace(scene, camera=dataclasses.replace(scene.camera, width=SIZE, height=SIZE))
    with serve(scene, backend=gpu_renderer.backend, frame_timeout=1.0, memory_limit=512 * 1024**2) as srv:
        yield srv


def open_page(browser, url: str, problems: list):
    page = browser.new_page()
    page.on("pageerror", lambda exc: problems.append(f"page error: {exc}"))
    page.on(
        "console", lambda m: problems.append(f"console {m.type}: {m.text}") if m.type == "error" else None
    )
    page.set_default_timeout(TIMEOUT_MS)
    page.goto(url)
    page.wait_for_function(
        "window.glphongTweak && window.glphongTweak.ready && window.glphongTweak.stats.frames > 0"
    )
    return page


@pytest.fixture
def page(browser, server, artifacts):
    problems = []
    page = open_page(browser, server.url, problems)
    yield page
    page.screenshot(path=str(artifacts / "page.png"))
    page.close()
    assert problems == []


def frames(page) -> int:
    return page.evaluate("window.glphongTweak.stats.frames")


def wait_new_frame(page, after: int) -> None:
    page.wait_for_function("n => window.glphongTweak.stats.frames > n", arg=after)


def wait_settled(page) -> None:
    """Until the frame for the page's latest change is on screen."""
    page.wait_for_function(
        "() => { const t = window.glphongTweak; return t.stats.lastSeq != null "
        "&& t.stats.lastSeq >= t.sentSeq(); }"
    )


def shown(page) -> np.ndarray:
    """The picture the page shows: its <img> as decoded by the browser (drawn on a canvas)."""
    import base64

    from PIL import Image

    url = page.evaluate("""() => {
        const img = document.getElementById('view');
        const c = document.createElement('canvas');
        c.width = img.naturalWidth; c.height = img.naturalHeight;
        c.getContext('2d').drawImage(img, 0, 0);
        return c.toDataURL('image/png');
    }""")
    png = base64.b64decode(url.split(",", 1)[1])
    return np.asarray(Image.open(io.BytesIO(png)).convert("RGB"), dtype=np.float32) / 255


def click_slider(page, selector: str, fraction: float) -> None:
    """Click a range slider's track at `fraction` of its width, as a user would."""
    page.locator(selector).scroll_into_view_if_needed()
    box = page.locator(selector).bounding_box()
    page.mouse.click(box["x"] + box["width"] * fraction, box["y"] + box["height"] / 2)


def open_tab(page, name: str) -> None:
    page.click(f'#tabs button[data-file="{name}"]')
    page.wait_for_function("n => document.querySelector('#tabs button.active').dataset.file === n", arg=name)


def editor_text(page) -> str:
    return page.evaluate("window.glphongTweak.editor.view.state.doc.toString()")


def select_in_editor(page, needle: str, after: bool = False, end: bool = False) -> int:
    """Select `needle` in the editor (or put the caret after it); its 1-based line number."""
    return page.evaluate(
        """([needle, after]) => {
        const view = window.glphongTweak.editor.view;
        const text = view.state.doc.toString();
        const i = text.indexOf(needle);
        if (i < 0) throw new Error('not in the editor: ' + needle);
        const sel = after ? {anchor: i + needle.length} : {anchor: i, head: i + needle.length};
        view.dispatch({selection: sel, scrollIntoView: true});
        view.focus();
        return view.state.doc.lineAt(i).number;
    }""",
        [needle, after],
    )


def marked(page) -> list:
    """(line, severity) of what the editor marks in the shown file."""
    return [(d["line"], d["severity"]) for d in page.evaluate("window.glphongTweak.editor.shown()")]


def test_moving_a_slider_changes_the_image(page):
    before = shown(page)
    n = frames(page)
    click_slider(page, "#kd", 0.02)  # diffuse almost off
    wait_new_frame(page, n)
    wait_settled(page)
    assert float(page.input_value("#kd")) < 0.1
    after = shown(page)
    assert after.mean() < before.mean() - 0.01
    n = frames(page)
    click_slider(page, "#background-r", 0.98)  # a red background
    wait_new_frame(page, n)
    wait_settled(page)
    corner = shown(page)[2, 2]
    assert corner[0] > 0.9 and corner[0] > corner[2] + 0.5


def test_a_broken_line_shows_its_error_and_line_the_image_stays_and_a_fix_renders(page):
    open_tab(page, "phong.frag")
    good = shown(page)
    n = frames(page)
    line = (
        select_in_editor(
            page, "f_color = vec4(phong_lighting(v_position, v_normal, v_color), 1.0);", after=True
        )
        + 1
    )
    page.keyboard.type("\n    f_color.rgb *= 0.5 this is broken;")
    error = page.locator("#error")
    error.wait_for(state="visible")
    assert error.inner_text().startswith(f"phong.frag:{line}: "), error.inner_text()
    page.wait_for_function("() => window.glphongTweak.editor.shown().length > 0")
    assert (line, "error") in marked(page)
    assert (
        page.locator(".cm-lint-marker-error").count() >= 1
        and page.locator(".cm-lintRange-error").count() >= 1
    )
    assert page.locator('#tabs button[data-file="phong.frag"]').get_attribute("class").count("has-error")
    assert page.locator("#stale").is_visible()
    page.wait_for_timeout(300)
    assert frames(page) == n  # no new image
    assert np.array_equal(shown(page), good)  # the last good image stays up
    # Fix it: delete the bad words, leaving a valid line that halves the colour.
    select_in_editor(page, " this is broken")
    page.keyboard.press("Backspace")
    error.wait_for(state="hidden")
    wait_new_frame(page, n)
    wait_settled(page)
    page.wait_for_function("() => window.glphongTweak.editor.shown().length === 0")
    assert page.locator(".cm-lint-marker-error").count() == 0
    fixed = shown(page)
    hit = np.abs(good - good[2, 2]).sum(2) > 0.1
    assert abs(fixed[hit].mean() - good[hit].mean() / 2) < 0.03


def test_a_declared_uniform_gets_a_slider_that_drives_the_image(page):
    open_tab(page, "phong.frag")
    select_in_editor(page, "out vec4 f_color;", after=True)
    page.keyboard.type("\nuniform float u_warp;")
    # Declared, not yet used: the compiler drops it, and the page says so.
    page.locator("#uniforms").get_by_text("u_warp is declared but not used").wait_for()
    select_in_editor(page, "phong_lighting(v_position, v_normal, v_color), 1.0)")
    page.keyboard.type("phong_lighting(v_position, v_normal, v_color) * (1.0 - u_warp), 1.0)")
    slider = page.locator("#u-u_warp")
    slider.wait_for()
    assert page.locator("#uniforms h3").filter(has_text="u_warp").inner_text().startswith("u_warp")
    wait_settled(page)
    before = shown(page)
    n = frames(page)
    click_slider(page, "#u-u_warp", 0.75)
    wait_new_frame(page, n)
    wait_settled(page)
    value = float(page.input_value("#u-u_warp"))
    assert 0.6 < value < 0.9
    after = shown(page)
    hit = np.abs(before - before[2, 2]).sum(2) > 0.1
    assert abs(after[hit].mean() - before[hit].mean() * (1 - value)) < 0.03


def test_dragging_orbits_the_camera_and_the_wheel_zooms(page):
    before = shown(page)
    eye = page.evaluate("window.glphongTweak.state().camera.eye.slice()")
    box = page.locator("#view").bounding_box()
    cx, cy = box["x"] + box["width"] / 2, box["y"] + box["height"] / 2
    n = frames(page)
    page.mouse.move(cx, cy)
    page.mouse.down()
    page.mouse.move(cx + 80, cy + 10, steps=5)
    page.mouse.up()
    wait_new_frame(page, n)
    wait_settled(page)
    moved = page.evaluate("window.glphongTweak.state().camera.eye.slice()")
    assert np.linalg.norm(np.subtract(moved, eye)) > 0.5
    orbited = shown(page)
    assert np.abs(orbited - before).mean() > 0.01
    n = frames(page)
    page.mouse.wheel(0, 400)  # zoom out: the knot gets smaller
    wait_new_frame(page, n)
    wait_settled(page)
    far = shown(page)
    bg = far[2, 2]
    assert (np.abs(far - bg).sum(2) > 0.1).mean() < (np.abs(orbited - bg).sum(2) > 0.1).mean()


def test_lights_can_be_added_and_removed_and_the_png_saved(page, tmp_path):
    count = page.locator("#lights h3").count()
    n = frames(page)
    page.click("#add-light")
    assert page.locator("#lights h3").count() == count + 1
    wait_new_frame(page, n)
    n = frames(page)
    for _ in range(count + 1):
        page.click("#light0-remove")
    assert page.locator("#lights h3").count() == 0
    wait_new_frame(page, n)
    wait_settled(page)
    unlit = shown(page)
    with page.expect_download() as info:
        page.click("#save-png")
    saved = tmp_path / "saved.png"
    info.value.save_as(saved)
    from PIL import Image

    with Image.open(saved) as img:
        assert img.format == "PNG" and img.size == (SIZE, SIZE)
        png = np.asarray(img.convert("RGB"), dtype=np.float32) / 255
    # Only ambient light: dimmer than with the rig, and the PNG is that state.
    assert np.abs(png - unlit).mean() < 0.02


def test_the_page_works_under_its_own_content_security_policy(playwright, server):
    """The other tests bypass the page's CSP (Playwright's waits evaluate strings); here the
    policy holds, and the page must still connect, draw and react."""
    import time

    with tempfile.TemporaryDirectory(prefix="glphong-chromium-") as profile:
        context = playwright.chromium.launch_persistent_context(
            profile, executable_path=str(CHROMIUM), headless=True, args=CHROMIUM_FLAGS
        )
        try:
            page = context.new_page()
            problems = []
            page.on("console", lambda m: problems.append(m.text) if m.type == "error" else None)
            page.on("pageerror", lambda exc: problems.append(str(exc)))
            page.goto(server.url)

            def poll(expression, timeout=TIMEOUT_MS / 1000):
                deadline = time.monotonic() + timeout
                while time.monotonic() < deadline:
                    if page.evaluate(expression):
                        return
                    time.sleep(0.05)
                raise AssertionError(f"{expression} stayed false; console: {problems}")

            poll("() => !!(window.glphongTweak && window.glphongTweak.stats.frames > 0)")
            click_slider(page, "#ks", 0.9)
            poll("() => window.glphongTweak.stats.lastSeq === window.glphongTweak.sentSeq()")
            assert "default-src 'self'" in page.evaluate(
                "() => fetch('/').then(r => r.headers.get('content-security-policy'))"
            )
            assert problems == []
        finally:
            context.close()


# -- issue 14 ------------------------------------------------------------------------------------------

PHONG_LINE = "f_color = vec4(phong_lighting(v_position, v_normal, v_color), 1.0);"
PHONG_FRAG = Path(__file__).resolve().parent.parent / "shaders" / "phong.frag"
#: Seconds a frame takes on llvmpipe at this size (which bounds each loop's iterations).
SLOW = (
    "float s = 0.0; for (int i = 0; i < 1000; i++) for (int j = 0; j < 1000; j++) "
    "for (int k = 0; k < 1000; k++) s += sin(float(i * j + k) * gl_FragCoord.x); f_color = vec4(s);"
)


def replace_in_editor(page, old: str, new: str) -> None:
    """Replace `old` by `new` in the shown file, as one edit (a paste, say)."""
    page.evaluate(
        """([old, text]) => {
        const view = window.glphongTweak.editor.view;
        const i = view.state.doc.toString().indexOf(old);
        if (i < 0) throw new Error('not in the editor: ' + old);
        view.dispatch({changes: {from: i, to: i + old.length, insert: text}, userEvent: 'input.paste'});
    }""",
        [old, new],
    )


def test_a_heavy_shader_leaves_the_page_responsive_names_the_limit_and_the_server_recovers(page, server):
    import time

    open_tab(page, "phong.frag")
    good = shown(page)
    replace_in_editor(page, PHONG_LINE, SLOW)
    page.wait_for_function(
        "() => document.getElementById('compile-status').textContent.startsWith('compiling')"
    )
    page.wait_for_timeout(400)  # the renderer is busy with it now
    start = time.monotonic()
    status = page.evaluate("() => fetch('/static/style.css').then(r => r.status)")
    assert status == 200 and time.monotonic() - start < 1.0  # the server answers meanwhile
    click_slider(page, "#ka", 0.9)  # and the page reacts
    assert float(page.input_value("#ka-value")) > 0.5
    error = page.locator("#error")
    error.wait_for(state="visible")
    text = error.inner_text()
    assert "1 s time limit" in text and "--frame-timeout" in text, text
    assert page.locator("#stale").inner_text().startswith("time limit hit")
    # Recovered: the slider's change is drawn with the last good program, at once.
    wait_settled(page)
    after = shown(page)
    assert after.mean() > good.mean() + 0.01
    assert page.evaluate("window.glphongTweak.stats.lastHeader.render_ms") < 1000


def test_an_include_outside_the_shader_folders_is_refused_and_reveals_nothing(page):
    open_tab(page, "phong.frag")
    line = select_in_editor(page, '#include "lighting.glsl"', after=True) + 1
    page.keyboard.type('\n#include "/etc/passwd"')
    error = page.locator("#error")
    error.wait_for(state="visible")
    assert error.inner_text() == (
        f'phong.frag:{line}: #include "/etc/passwd" not found: an include names '
        f"a file inside the shader folders"
    )
    page.wait_for_function("() => window.glphongTweak.editor.shown().length > 0")
    assert (line, "error") in marked(page)
    content = page.content()
    assert "root:" not in content and "glphong-tweak-" not in content


def test_the_page_needs_its_token_and_keeps_it_in_a_cookie(browser, server):
    base = server.url.split("?")[0]
    page = browser.new_page()
    try:
        response = page.goto(base)
        assert response.status == 403 and "token" in page.content()
        response = page.goto(server.url)
        assert response.status == 200
        page.wait_for_function("window.glphongTweak && window.glphongTweak.stats.frames > 0")
        response = page.goto(base)  # the cookie now carries it
        assert response.status == 200
        page.wait_for_function("window.glphongTweak && window.glphongTweak.stats.frames > 0")
    finally:
        page.close()


def test_two_pages_show_one_state(browser, server, page):
    problems = []
    other = open_page(browser, server.url, problems)
    try:
        count = page.locator("#lights h3").count()
        page.click("#light0-remove")
        other.wait_for_function("n => document.querySelectorAll('#lights h3').length === n", arg=count - 1)
        other.click("#add-light")
        page.wait_for_function("n => document.querySelectorAll('#lights h3').length === n", arg=count)
        click_slider(page, "#kd", 0.1)
        value = page.input_value("#kd-value")
        other.wait_for_function("v => document.getElementById('kd-value').value === v", arg=value)
        # An edit on one page reaches the other's editor; its own edit then starts from it.
        open_tab(page, "phong.frag")
        open_tab(other, "phong.frag")
        select_in_editor(page, "out vec4 f_color;", after=True)
        page.keyboard.type("\n// from the first page")
        other.wait_for_function(
            "() => window.glphongTweak.editor.view.state.doc.toString().includes('// from the first page')"
        )
        select_in_editor(other, "// from the first page", after=True)
        other.keyboard.type(" and the second")
        page.wait_for_function(
            "() => window.glphongTweak.editor.view.state.doc.toString()"
            ".includes('// from the first page and the second')"
        )
        other.select_option("#shading", "gouraud")
        page.wait_for_function("() => document.getElementById('shading').value === 'gouraud'")
    finally:
        other.close()
    assert problems == []


def test_tab_and_shift_tab_indent_and_outdent_the_selection(page):
    open_tab(page, "phong.frag")
    before = editor_text(page)
    page.evaluate("""() => {
        const view = window.glphongTweak.editor.view;
        const doc = view.state.doc;
        view.dispatch({selection: {anchor: doc.line(6).from, head: doc.line(8).to}});
        view.focus();
    }""")
    page.keyboard.press("Tab")
    lines = editor_text(page).split("\n")
    assert lines[5:8] == ["    " + line for line in before.split("\n")[5:8]]
    page.keyboard.press("Shift+Tab")
    assert editor_text(page) == before
    select_in_editor(page, "void main() {", after=True)
    page.keyboard.press("Enter")  # auto-indent inside the braces
    page.keyboard.type("x;")
    assert "void main() {\n    x;\n" in editor_text(page)
    # Tab with nothing selected: spaces to the next indent stop at the caret.
    page.evaluate(
        "() => { const v = window.glphongTweak.editor.view; const t = v.state.doc.toString(); "
        "v.dispatch({selection: {anchor: t.indexOf('    x;') + 2}}); v.focus(); }"
    )
    page.keyboard.press("Tab")  # the caret is at column 2: two spaces to column 4
    assert "void main() {\n      x;\n" in editor_text(page)
    page.keyboard.press("Shift+Tab")  # the line one indent unit (4 spaces) out
    assert "void main() {\n  x;\n" in editor_text(page)


def test_undo_history_is_kept_per_file_across_tab_switches(page):
    open_tab(page, "phong.frag")
    frag = editor_text(page)
    select_in_editor(page, "out vec4 f_color;", after=True)
    page.keyboard.type(" // one")
    open_tab(page, "lighting.glsl")
    lighting = editor_text(page)
    select_in_editor(page, "#define NUM_LIGHTS 1", after=True)
    page.keyboard.type(" // two")
    open_tab(page, "phong.frag")
    assert "// one" in editor_text(page)
    page.keyboard.press("Control+z")
    assert editor_text(page) == frag  # phong.frag's own edit undone, not lighting.glsl's
    open_tab(page, "lighting.glsl")
    assert "// two" in editor_text(page)
    page.evaluate("window.glphongTweak.editor.focus()")
    page.keyboard.press("Control+z")
    assert editor_text(page) == lighting
    open_tab(page, "phong.frag")
    page.evaluate("window.glphongTweak.editor.focus()")
    page.keyboard.press("Control+Shift+z")  # redo: phong.frag's history is still there
    assert "// one" in editor_text(page)


def test_the_page_never_scrolls_and_its_numbers_keep_their_widths(page):
    def top(selector):
        return page.locator(selector).bounding_box()["y"]

    open_tab(page, "phong.frag")
    header, tabs = top("header"), top("#tabs")
    long = "\n".join(f"// line {i}" for i in range(600))
    replace_in_editor(page, "out vec4 f_color;", "out vec4 f_color;\n" + long + "\nthis is broken;")
    error = page.locator("#error")
    error.wait_for(state="visible")
    page.evaluate(
        "() => { const v = window.glphongTweak.editor.view; v.dispatch({selection: {anchor: "
        "v.state.doc.length}, scrollIntoView: true}); v.focus(); }"
    )
    page.keyboard.press("Control+End")
    page.mouse.wheel(0, 5000)
    page.wait_for_timeout(200)
    assert page.evaluate("window.scrollY") == 0
    assert page.evaluate("document.scrollingElement.scrollHeight <= window.innerHeight")
    assert (top("header"), top("#tabs")) == (header, tabs)
    box = error.bounding_box()
    assert box["y"] >= 0 and box["y"] + box["height"] <= page.viewport_size["height"]
    assert page.evaluate("window.glphongTweak.editor.view.scrollDOM.scrollTop") > 1000  # its own box
    # A number box holds -4773.9 without clipping; the timing line keeps its width.
    page.fill("#light0-x-value", "-4773.9")
    assert page.evaluate(
        "(() => { const e = document.getElementById('light0-x-value'); "
        "return e.scrollWidth <= e.clientWidth; })()"
    )
    widths = set()
    for i in range(3):
        n = frames(page)
        click_slider(page, "#ka", 0.2 + 0.3 * i)
        wait_new_frame(page, n)
        widths.add(page.locator("#timing-draw").bounding_box()["width"])
    assert len(widths) == 1


def test_each_mode_keeps_its_own_last_good_program(page):
    open_tab(page, "phong.frag")
    good = shown(page)
    n = frames(page)
    select_in_editor(page, PHONG_LINE, after=True)
    page.keyboard.type("\n    this is broken;")
    page.locator("#error").wait_for(state="visible")
    page.select_option("#shading", "gouraud")
    page.locator("#error").wait_for(state="hidden")  # gouraud compiles: phong.frag is not its file
    wait_new_frame(page, n)
    wait_settled(page)
    n = frames(page)
    page.select_option("#shading", "phong")
    page.locator("#error").wait_for(state="visible")  # the page's phong.frag is still broken
    wait_new_frame(page, n)
    wait_settled(page)
    assert page.evaluate("window.glphongTweak.stats.lastHeader.shading") == "phong"
    assert np.abs(shown(page) - good).mean() < 1 / 255  # drawn with phong's own last good program


def test_a_new_mode_is_a_copy_under_a_new_name(page):
    page.fill("#new-mode-name", "toon")
    page.click("#new-mode")
    page.wait_for_function("() => document.getElementById('shading').value === 'toon'")
    page.locator('#tabs button[data-file="toon.frag"]').wait_for()
    open_tab(page, "toon.frag")
    n = frames(page)
    replace_in_editor(page, PHONG_LINE, "f_color = vec4(1.0, 0.0, 0.0, 1.0);")
    wait_new_frame(page, n)
    wait_settled(page)
    assert page.evaluate("window.glphongTweak.stats.lastHeader.shading") == "toon"
    image = shown(page)
    hit = np.abs(image - image[2, 2]).sum(2) > 0.1
    assert np.allclose(np.median(image[hit], 0), [1, 0, 0], atol=0.05)  # (JPEG blurs the edges)


def test_screenshot_of_the_editor_for_the_readme(page, artifacts):
    """docs/tweak_page.png: the page with a compile error and a warning marked in the editor."""
    open_tab(page, "phong.frag")
    replace_in_editor(page, "in vec3 v_color;", "in vec3 v_color;\nin vec3 v_tangent;")
    replace_in_editor(
        page,
        PHONG_LINE,
        "vec3 c = phong_lighting(v_position, v_normal, v_color);\n"
        "    float gain = u_gain;\n"
        "    vec2 q = 1.0;\n"
        "    f_color = vec4(c + 0.0 * v_tangent, 1.0) * gain;",
    )
    page.locator("#error").wait_for(state="visible")
    page.wait_for_function("() => window.glphongTweak.editor.shown().length >= 2")
    lines = [line for line, severity in marked(page) if severity == "error"]
    # The lines of `gain` and `q` in the edited file (one line was added above the edit).
    at = 1 + next(i for i, text in enumerate(PHONG_FRAG.read_text().splitlines()) if PHONG_LINE in text)
    assert at + 2 in lines and at + 3 in lines, lines  # every message at its line, not only the first
    page.wait_for_timeout(300)
    page.screenshot(path=str(artifacts / "tweak_page.png"))


def test_the_editor_searches_and_matches_brackets(page):
    open_tab(page, "phong.frag")
    page.evaluate("window.glphongTweak.editor.focus()")
    page.keyboard.press("Control+f")
    field = page.locator(".cm-search input[name=search]")
    field.wait_for()
    field.fill("f_color")
    page.keyboard.press("Enter")
    assert page.locator(".cm-searchMatch").count() >= 2  # the declaration and the assignment
    page.keyboard.press("Escape")
    select_in_editor(page, "void main() {", after=True)  # the caret after an opening brace
    assert page.locator(".cm-matchingBracket").count() == 2


# -- scenes of several objects (issue 10) ---------------------------------------------------------


@pytest.fixture
def objects_page(browser, gpu_renderer, artifacts):
    """The page on a scene of three spheres and a textured card, 320 x 240."""
    from glphong.tweak.server import serve

    problems: list = []
    with serve(three_objects(320, 240), backend=gpu_renderer.backend) as srv:
        page = open_page(browser, srv.url, problems)
        yield page, srv
        page.screenshot(path=str(artifacts / "objects_page.png"))
        page.close()
    assert problems == []


def test_choosing_an_object_in_the_list_puts_its_material_on_the_sliders_and_a_slider_edits_it(objects_page):
    import glphong

    page, server = objects_page
    items = page.locator("#objects .object")
    assert items.count() == 4
    assert page.locator("#objects .object.selected").inner_text().startswith("object 1")
    # the list marks the textured object and says each mesh's size
    assert [items.nth(i).locator(".badge.textured").count() for i in range(4)] == [0, 0, 0, 1]
    assert "1,280 tri" in items.nth(0).inner_text() and "72 tri" in items.nth(3).inner_text()
    assert float(page.input_value("#shininess-value")) == 24
    page.click("#object1")
    assert page.locator("#object1").get_attribute("aria-selected") == "true"
    assert page.locator("#material-of").inner_text() == "object 2"
    assert float(page.input_value("#shininess-value")) == 60  # object 2's own material
    assert float(page.input_value("#color-b-value")) == pytest.approx(0.9)
    page.wait_for_function("() => window.glphongTweak.state().object === 1")
    wait_settled(page)
    before = shown(page)
    n = frames(page)
    click_slider(page, "#kd", 0.01)  # object 2's diffuse almost off
    wait_new_frame(page, n)
    wait_settled(page)
    after = shown(page)
    scene = server.session.snapshot()[0]
    assert scene.objects[1].material.kd < 0.1
    assert [o.material.kd for o in scene.objects[::2]] == [0.7, 0.9]  # the others keep theirs
    ids = glphong.render(scene, backend="cpu", outputs="object_id").object_id
    changed = np.abs(after - before).max(axis=2) > 12 / 255
    assert changed[ids == 1].mean() > 0.3
    assert changed[ids == 0].mean() < 0.01 and changed[ids == 3].mean() < 0.01
    # choosing another object and back shows each one's material as edited
    page.click("#object3")
    assert float(page.input_value("#ka-value")) == pytest.approx(0.3)
    page.click("#object1")
    assert float(page.input_value("#kd-value")) < 0.1


def test_a_second_page_follows_the_chosen_object(browser, objects_page):
    page, server = objects_page
    problems: list = []
    other = open_page(browser, server.url, problems)
    try:
        page.click("#object2")
        other.wait_for_function("() => document.querySelector('#object2').classList.contains('selected')")
        assert float(other.input_value("#ka-value")) == pytest.approx(0.3)
        assert other.locator("#material-of").inner_text() == "object 3"
    finally:
        other.close()
    assert problems == []


BOX_TEXTURED = Path(__file__).resolve().parent.parent.parent / "shared" / "data" / "gltf" / "BoxTextured.gltf"


@pytest.mark.skipif(not BOX_TEXTURED.is_file(), reason=f"{BOX_TEXTURED} is absent (a Khronos glTF sample)")
def test_a_textured_gltf_shows_its_texture_on_the_page(browser, gpu_renderer, artifacts):
    import glphong
    from glphong.tweak.server import serve
    from glphong.tweak.state import page_lights

    scene = glphong.load_scene(BOX_TEXTURED, width=SIZE, height=SIZE)
    problems: list = []
    with serve(scene, backend=gpu_renderer.backend) as srv:
        page = open_page(browser, srv.url, problems)
        try:
            assert page.locator("#object0 .badge.textured").count() == 1
            image = shown(page)
            page.screenshot(path=str(artifacts / "textured_page.png"))
        finally:
            page.close()
    assert problems == []
    expected = glphong.render(page_lights(scene), backend=gpu_renderer.backend)
    grey = glphong.render(
        page_lights(
            dataclasses.replace(
                scene, objects=(dataclasses.replace(scene.objects[0], material=glphong.Material()),)
            )
        ),
        backend=gpu_renderer.backend,
    )
    diff = glphong.compare(image, expected)
    assert diff.frac_over(16 / 255) < 0.02, diff.summary()  # the page shows a JPEG of the frame
    assert glphong.compare(image, grey).frac_over(0.1) > 0.05  # the texture, not a plain box


def test_lights_keep_their_kind_and_the_material_shows_its_maps_and_alpha(browser, gpu_renderer, artifacts):
    from glphong.tweak.server import serve

    problems: list = []
    with serve(spot_lit_floor(SIZE), backend=gpu_renderer.backend) as srv:
        page = open_page(browser, srv.url, problems)
        try:
            kinds = [page.inner_text(f"#light{i}-kind") for i in range(3)]
            assert kinds == ["point", "spot", "directional"]
            assert (
                page.locator("#light1-inner-cone").count() == 1 and page.locator("#light0-yaw").count() == 0
            )
            assert page.locator("#light2-yaw").count() == 1 and page.locator("#light2-x").count() == 0
            n = frames(page)
            page.check("#light1-shadow")
            wait_new_frame(page, n)
            wait_settled(page)
            assert [x.shadow for x in srv.session.snapshot()[0].lights] == [False, True, False]
            page.fill("#light1-outer-cone-value", "28")
            page.press("#light1-outer-cone-value", "Enter")
            wait_settled(page)
            assert srv.session.snapshot()[0].lights[1].outer_cone == 28
            sent = page.evaluate("window.glphongTweak.sentSeq()")
            page.fill("#light1-inner-cone-value", "40")  # above the outer cone: refused on the page
            page.press("#light1-inner-cone-value", "Enter")
            page.wait_for_selector("#notice:not([hidden])")
            assert "inner cone must be less than the outer cone (28 degrees)" in page.inner_text("#notice")
            assert page.evaluate("window.glphongTweak.sentSeq()") == sent
            assert srv.session.snapshot()[0].lights[1].inner_cone == 20
            assert page.input_value("#light1-inner-cone-value") == "20"  # the box shows the value kept
            page.fill("#light2-pitch-value", "-90")  # the sun straight down -y
            page.press("#light2-pitch-value", "Enter")
            wait_settled(page)
            assert np.allclose(srv.session.snapshot()[0].lights[2].direction, [0, -1, 0], atol=1e-6)
            # The floor's maps, each with its size and a thumbnail the server drew.
            assert page.inner_text("#map-normal_texture") == "normal map 6x8"
            page.wait_for_function(
                "() => [...document.querySelectorAll('#maps img')]"
                ".every((i) => i.complete && i.naturalWidth > 0)"
            )
            assert page.evaluate("document.querySelector('#map-texture img').naturalWidth") == 16
            page.fill("#opacity-value", "0.5")
            page.press("#opacity-value", "Enter")
            page.select_option("#alpha-mode", "blend")
            wait_settled(page)
            floor = srv.session.snapshot()[0].objects[0].material
            assert (floor.opacity, floor.alpha_mode) == (0.5, "blend")
            page.screenshot(path=str(artifacts / "lights_maps_page.png"))
            page.click("#object1")  # the ball has no maps
            page.wait_for_selector("#map-texture.absent")
            assert page.inner_text("#map-texture") == "base colour: none"
            assert page.input_value("#alpha-mode") == "opaque"
        finally:
            page.close()
    assert problems == []
