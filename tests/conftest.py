"""Shared fixtures: backends, the course scene (skipped when ../shared is absent), artifacts."""

from __future__ import annotations

import os
import signal
import tempfile
from pathlib import Path

import pytest

# A run started in the background by a non-interactive shell (``cmd &``) ignores SIGINT, and the
# programs it starts inherit that: the tests that press Ctrl-C on a batch or a watch would see it
# ignored. Restore Python's handler so the programs under test start with SIGINT delivered.
if signal.getsignal(signal.SIGINT) is signal.SIG_IGN:
    signal.signal(signal.SIGINT, signal.default_int_handler)

ROOT = Path(__file__).resolve().parent.parent
COURSE_SCENE = ROOT.parent / "shared" / "data" / "h3.npy"
#: Where failing comparisons write their pictures (docs/conventions.md section 6: somewhere a
#: developer finds it): outside the checkout, in the temporary folder, and named at the end of
#: the run when anything was written there.
ARTIFACTS = Path(
    os.environ.get("GLPHONG_TEST_ARTIFACTS") or Path(tempfile.gettempdir()) / "glphong-test-artifacts"
)


def backend_available(name: str) -> bool:
    import glphong

    try:
        glphong.Renderer(name).close()
        return True
    except glphong.BackendUnavailable:
        return False


def _backend_renderer(name: str):
    import glphong

    try:
        r = glphong.Renderer(name)
    except glphong.BackendUnavailable as exc:
        pytest.skip(f"{name} unavailable: {exc}")
    return r


@pytest.fixture(scope="session")
def egl_renderer():
    r = _backend_renderer("egl")
    yield r
    r.close()


@pytest.fixture(scope="session")
def osmesa_renderer():
    r = _backend_renderer("osmesa")
    yield r
    r.close()


@pytest.fixture(scope="session")
def gpu_renderer():
    """Whichever GL backend starts (EGL first): the GPU path under test."""
    import glphong

    try:
        r = glphong.Renderer("auto")
    except glphong.BackendUnavailable as exc:  # pragma: no cover
        pytest.skip(str(exc))
    if r.backend == "cpu":
        pytest.skip("no OpenGL backend on this machine")
    yield r
    r.close()


@pytest.fixture
def server(gpu_renderer, tweak_scene):
    """A tweak page's server of the module's `tweak_scene` fixture (gpu_renderer: skips where
    no OpenGL backend starts)."""
    from glphong.tweak.server import serve

    with serve(tweak_scene, backend=gpu_renderer.backend) as srv:
        yield srv


@pytest.fixture
def page(server):
    """A websocket client of `server` (`support.tweak.Page`), closed after the test."""
    from support.tweak import Page

    p = Page(server)
    yield p
    p.close()


@pytest.fixture(scope="session")
def course_path() -> Path:
    if not COURSE_SCENE.is_file():
        pytest.skip(
            f"the course scene {COURSE_SCENE} is not present (it lives in ../shared, outside the repository)"
        )
    return COURSE_SCENE


@pytest.fixture(scope="session")
def course_dict(course_path):
    from glphong.course import read_course_file

    return read_course_file(course_path)


@pytest.fixture
def artifacts(request) -> Path:
    """A folder for this test's pictures, kept after the run."""
    folder = ARTIFACTS / request.node.name.replace("/", "_").replace("[", "-").replace("]", "")
    folder.mkdir(parents=True, exist_ok=True)
    return folder


def pytest_terminal_summary(terminalreporter) -> None:
    """Name the artefacts folder when this run wrote pictures there."""
    if ARTIFACTS.is_dir() and any(ARTIFACTS.iterdir()):
        terminalreporter.write_line(f"test pictures: {ARTIFACTS}")
