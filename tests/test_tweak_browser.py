"""The tweak page end to end in a real headless browser (Debian's chromium, driven by
Playwright; issue 5): sliders change the image, a broken line shows its error and line while
the last good image stays, a fix gives a new image, a declared uniform gets a slider."""

from __future__ import annotations

import dataclasses
import io
import tempfile
from pathlib import Path

import numpy as np
import pytest

CHROMIUM = Path("/usr/bin/chromium")
if not CHROMIUM.is_file():
    pytest.skip(f"{CHROMIUM} is missing (apt-get install chromium); the browser tests need it "
                f"and never download a browser", allow_module_level=True)
sync_api = pytest.importorskip("playwright.sync_api", reason="playwright (its Python package) is "
                               "not installed: pip install -e '.[test]'")
pytest.importorskip("starlette", reason="the tweak extra (starlette) is not installed")

from glphong.model import default_scene

#: The network is closed here: without these chromium floods refused connections.
CHROMIUM_FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                  "--disable-background-networking", "--disable-component-update", "--disable-sync"]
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
            profile, executable_path=str(CHROMIUM), headless=True, args=CHROMIUM_FLAGS,
            viewport={"width": 1400, "height": 860}, accept_downloads=True,
            bypass_csp=True)  # Playwright's own waits evaluate strings; the page itself does not
        yield context
        context.close()


@pytest.fixture
def server(gpu_renderer):  # gpu_renderer: skips where no OpenGL backend starts
    from glphong.tweak.server import serve

    scene = default_scene()
    scene = dataclasses.replace(scene, camera=dataclasses.replace(scene.camera, width=SIZE, height=SIZE))
    with serve(scene, backend=gpu_renderer.backend) as srv:
        yield srv


@pytest.fixture
def page(browser, server, artifacts):
    page = browser.new_page()
    problems = []
    page.on("pageerror", lambda exc: problems.append(f"page error: {exc}"))
    page.on("console", lambda m: problems.append(f"console {m.type}: {m.text}") if m.type == "error" else None)
    page.set_default_timeout(TIMEOUT_MS)
    page.goto(server.url)
    page.wait_for_function("window.glphongTweak && window.glphongTweak.ready && "
                           "window.glphongTweak.stats.frames > 0")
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
    page.wait_for_function("() => { const t = window.glphongTweak; return t.stats.lastSeq != null "
                           "&& t.stats.lastSeq >= t.sentSeq(); }")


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


def select_in_editor(page, needle: str, after: bool = False) -> int:
    """Select `needle` in the editor (or put the caret after it); its 1-based line number."""
    return page.evaluate("""([needle, after]) => {
        const ta = document.getElementById('source');
        const i = ta.value.indexOf(needle);
        if (i < 0) throw new Error('not in the editor: ' + needle);
        ta.focus();
        if (after) ta.setSelectionRange(i + needle.length, i + needle.length);
        else ta.setSelectionRange(i, i + needle.length);
        return ta.value.slice(0, i).split('\\n').length;
    }""", [needle, after])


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
    line = select_in_editor(page, "f_color = vec4(phong_lighting(v_position, v_normal, v_color), 1.0);",
                            after=True) + 1
    page.keyboard.type("\n    f_color.rgb *= 0.5 this is broken;")
    error = page.locator("#error")
    error.wait_for(state="visible")
    assert error.inner_text().startswith(f"phong.frag:{line}: "), error.inner_text()
    assert page.locator("#gutter .error-line").inner_text() == str(line)
    assert page.locator("#mark").is_visible()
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
    assert page.locator("#gutter .error-line").count() == 0 and not page.locator("#mark").is_visible()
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
            profile, executable_path=str(CHROMIUM), headless=True, args=CHROMIUM_FLAGS)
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
                "() => fetch('/').then(r => r.headers.get('content-security-policy'))")
            assert problems == []
        finally:
            context.close()
