"""Pictures in Jupyter through IPython's display machinery (issue 13, item 20)."""

from __future__ import annotations

import io

import numpy as np
import pytest
from PIL import Image

import glphong

IPython = pytest.importorskip("IPython", reason="IPython is in the test extra")


def _png(data) -> np.ndarray:
    if isinstance(data, str):  # what a notebook stores: base64 of the bytes
        import base64

        data = base64.b64decode(data)
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    return np.asarray(Image.open(io.BytesIO(data)))


@pytest.fixture(scope="module")
def shell():
    from IPython.core.interactiveshell import InteractiveShell

    return InteractiveShell.instance()


def _scene(width=400, height=300):
    import trimesh

    tm = trimesh.creation.icosphere(3)
    return glphong.Scene(tm, *glphong.frame(tm, width, height))


def test_a_scene_shows_a_small_preview(shell):
    scene = _scene()
    data, _ = shell.display_formatter.format(scene)
    assert "image/png" in data
    preview = _png(data["image/png"])
    assert preview.shape == (192, 256, 3)  # at most 256 pixels, the scene's aspect
    full = glphong.render(scene)
    assert abs(np.mean(preview.any(axis=2)) - np.mean(full.any(axis=2))) < 0.02


def test_show_displays_an_image_inline(shell):
    from IPython.utils.capture import capture_output

    image = glphong.render(_scene(80, 60), backend="cpu")
    with capture_output() as captured:
        glphong.show(image)
    assert len(captured.outputs) == 1
    shown = _png(captured.outputs[0].data["image/png"])
    assert np.array_equal(shown, glphong.images.to_uint8(image))
    with capture_output() as captured:
        glphong.show(_scene(80, 60))  # a scene is rendered, at its own size
        glphong.show(glphong.Mesh.from_trimesh(__import__("trimesh").creation.box()))
    assert [_png(o.data["image/png"]).shape for o in captured.outputs] == [(60, 80, 3), (512, 512, 3)]
    assert isinstance(image, np.ndarray)  # rendering still returns plain arrays
    with pytest.raises(glphong.InvalidTypeError, match="image_or_scene: expected an"):
        glphong.show("picture.png")
