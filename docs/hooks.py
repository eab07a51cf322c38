"""MkDocs hooks (mkdocs.yml: ``hooks``): what the site shows of glphong is made by glphong while
the site builds, so that it cannot go stale.

- The gallery's pictures are rendered with glphong (the built-in model always; the course scene
  where ``../shared/data/h3.npy`` is present) and added to the site as generated files.
- ``<!-- glphong-gallery -->`` in a page becomes the gallery: each picture with its caption and
  the code that makes it.
- ``<!-- glphong-help: COMMAND -->`` becomes that command's ``--help``, and
  ``<!-- glphong-run: info -->`` the output of ``glphong info`` on the machine that built the site.
- A citation of the conventions in a docstring ("CONVENTIONS 4", "docs/conventions.md section 4")
  becomes a link to that section of the conventions page.
"""

from __future__ import annotations

import contextlib
import dataclasses
import io
import os
import re
from pathlib import Path
from typing import Callable, NamedTuple

import numpy as np
from mkdocs.structure.files import File, Files

ROOT = Path(__file__).resolve().parent.parent
#: The course scene, beside the checkout (docs/conventions.md section 7); optional.
COURSE_SCENE = ROOT.parent / "shared" / "data" / "h3.npy"
GALLERY_DIR = "gallery"
HELP_WIDTH = "96"


class Picture(NamedTuple):
    name: str  # file name under gallery/
    section: str
    caption: str
    code: str  # what a reader runs to make the same picture
    make: Callable[[], np.ndarray]  # (H, W, 3) float in [0, 1] or uint8


def _pictures() -> list[Picture]:
    import glphong
    from glphong.demo import contact_sheet, demo_images
    from glphong.knot import default_scene

    knot = default_scene(320, 320)

    def strip(*images: np.ndarray) -> np.ndarray:
        return np.concatenate(images, axis=1)

    pictures = [
        Picture(
            "knot_phong.png",
            "The built-in model",
            "Phong shading: normals interpolated, lit per fragment.",
            "glphong render -o knot.png --size 320x320",
            lambda: glphong.render(knot, "phong"),
        ),
        Picture(
            "knot_modes.png",
            "The built-in model",
            "Left to right: Phong, Gouraud (lit per vertex, colour interpolated), flat (one "
            "normal a triangle). Gouraud blurs the highlights: it only lights the vertices.",
            "for m in phong gouraud flat; do glphong render -o knot_$m.png --size 320x320 --shading $m; done",
            lambda: strip(*(glphong.render(knot, mode) for mode in ("phong", "gouraud", "flat"))),
        ),
        Picture(
            "knot_msaa.png",
            "The built-in model",
            "Left: one sample a pixel (what the oracle reproduces); right: 4x multisampling.",
            "glphong render -o knot_msaa.png --size 320x320 --samples 4",
            lambda: strip(glphong.render(knot, "phong"), _render_msaa(knot)),
        ),
        Picture(
            "knot_compare.png",
            "GPU against the oracle",
            "Left to right: the GPU, the NumPy oracle, and the heat map of their difference "
            "(what `glphong compare` writes).",
            "glphong compare -o report.png --size 320x320",
            _compare_knot,
        ),
        Picture(
            "knot_demo.png",
            "The course demo",
            "`glphong demo`: each lighting term alone and all together, in Gouraud and Phong shading.",
            "glphong demo -o demo_out --size 240x240",
            lambda: contact_sheet(demo_images(default_scene(240, 240)), tile=240),
        ),
    ]
    if _gpu_backend() is None:  # the CPU fallback: no multisampling, and nothing to compare
        gpu_only = ("knot_msaa.png", "knot_compare.png")
        pictures = [p for p in pictures if p.name not in gpu_only]
    if COURSE_SCENE.is_file():
        from glphong.course import render_course_framed

        dog = glphong.load_scene(COURSE_SCENE)
        dog = dataclasses.replace(dog, camera=dataclasses.replace(dog.camera, width=384, height=384))
        pictures.append(
            Picture(
                "course_framing.png",
                "The course scene",
                "The course's `h3.npy`. Left: the main API (`glphong render`), the dog's head on the "
                "left. Right: the course's framing (`glphong demo`, `glphong.course.render_object`), "
                "mirrored, the head on the right (docs/conventions.md section 4).",
                "glphong render h3.npy -o dog.png --size 384x384",
                lambda: strip(glphong.render(dog, "phong"), render_course_framed(dog, "phong")),
            )
        )
    return pictures


def _compare_knot() -> np.ndarray:
    import glphong
    from glphong.compare import compare, side_by_side
    from glphong.knot import default_scene

    knot = default_scene(320, 320)
    gpu, cpu = glphong.render(knot, "phong"), glphong.render(knot, "phong", backend="cpu")
    diff = compare(gpu, cpu)
    _notes["knot_compare.png"] = f"This build measured: `{diff.summary()}`."
    return side_by_side(gpu, cpu, diff)


def _render_msaa(scene) -> np.ndarray:
    import glphong

    with glphong.Renderer("auto", samples=4) as r:
        return r.render(scene, "phong")


_rendered: list[Picture] = []
_notes: dict[str, str] = {}  # figures measured while a picture was made, by file name
_backend = ""


def on_files(files: Files, config) -> Files:
    """Render the gallery and add its PNGs to the site."""
    global _backend
    from glphong.images import encode_png, to_uint8

    _rendered.clear()
    _notes.clear()
    for picture in _pictures():
        image = picture.make()
        png = encode_png(image if image.dtype == np.uint8 else to_uint8(image))
        files.append(File.generated(config, f"{GALLERY_DIR}/{picture.name}", content=png))
        _rendered.append(picture)
    _backend = _gpu_backend() or "the CPU oracle (no OpenGL backend started)"
    return files


def _gpu_backend() -> str | None:
    """'egl (llvmpipe ...)': the GL backend `glphong.render` uses here, or None."""
    import glphong

    try:
        with glphong.Renderer("auto", cpu_fallback=False) as r:
            return f"{r.backend} ({r.info['renderer']})"
    except glphong.BackendUnavailable:
        return None


def _gallery_markdown() -> str:
    out: list[str] = [f"Rendered by glphong {_version()} on {_backend} when this site was built."]
    section = None
    for picture in _rendered:
        if picture.section != section:
            section = picture.section
            out.append(f"## {section}")
        note = f" {_notes[picture.name]}" if picture.name in _notes else ""
        out.append(f"![{picture.caption}]({GALLERY_DIR}/{picture.name})\n\n{picture.caption}{note}")
        out.append(f"```sh\n{picture.code}\n```")
    if not COURSE_SCENE.is_file():
        out.append(
            "## The course scene\n\nNot shown: the course scene `h3.npy` was not beside "
            "the checkout (`../shared/data/h3.npy`) when this site was built."
        )
    return "\n\n".join(out)


def _version() -> str:
    import glphong

    return glphong.__version__


def _command_output(argv: list[str]) -> str:
    """What `glphong ARGV` prints (its --help exits, which is caught here)."""
    from glphong.cli import main

    buffer = io.StringIO()
    old = os.environ.get("COLUMNS")
    os.environ["COLUMNS"] = HELP_WIDTH  # argparse wraps to this width
    try:
        with contextlib.redirect_stdout(buffer), contextlib.suppress(SystemExit):
            main(argv)
    finally:
        if old is None:
            del os.environ["COLUMNS"]
        else:
            os.environ["COLUMNS"] = old
    return buffer.getvalue().rstrip()


_CITATION = re.compile(r"(?:CONVENTIONS|docs/conventions\.md section) (\d+)")


def _section_anchors(config) -> dict[str, str]:
    """Section number -> the heading's anchor on the conventions page ("## 4. Camera and
    image" -> "4-camera-and-image", as the toc extension makes it)."""
    from markdown.extensions.toc import slugify  # type: ignore[import-untyped]  # Markdown ships no types

    text = (Path(config["docs_dir"]) / "conventions.md").read_text(encoding="utf-8")
    return {m.group(1): slugify(m.group(0)[3:], "-") for m in re.finditer(r"^## (\d+)\. .+$", text, re.M)}


def on_page_content(html: str, page, config, files) -> str:
    """Link the API reference's citations of the conventions to their sections."""
    if page.file.src_uri == "conventions.md":
        return html
    from mkdocs.utils import get_relative_url

    anchors = _section_anchors(config)
    base = get_relative_url("conventions/", page.url)

    def link(m: re.Match) -> str:
        anchor = anchors.get(m.group(1))
        if anchor is None:
            return m.group(0)
        return f'<a href="{base}#{anchor}">{m.group(0)}</a>'

    return _CITATION.sub(link, html)


def on_page_markdown(markdown: str, page, config, files) -> str:
    """Fill in the gallery, each command's --help and `glphong info`."""
    markdown = markdown.replace("<!-- glphong-gallery -->", _gallery_markdown())
    markdown = re.sub(
        r"<!-- glphong-help: (\w+) -->",
        lambda m: f"```text\n{_command_output([m.group(1), '--help'])}\n```",
        markdown,
    )
    return re.sub(
        r"<!-- glphong-run: (\w+) -->",
        lambda m: f"```text\n$ glphong {m.group(1)}\n{_command_output([m.group(1)])}\n```",
        markdown,
    )
