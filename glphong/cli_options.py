"""The options the scene commands share (render, compare, demo, tweak, watch): argument
types, the flags that override what a scene input gives, and reading that input.

Below every command module (`glphong.cli` and the modules that register sub-commands import
it; it imports none of them).
"""

from __future__ import annotations

import argparse
import math
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from dataclasses import replace
from pathlib import Path
from typing import TYPE_CHECKING

from .errors import GlphongError
from .mesh_files import DEFAULT_CREASE_ANGLE as DEFAULT_CREASE
from .mesh_files import MESH_SUFFIXES
from .renderer import BACKENDS as BACKEND_CHOICES  # one list, in renderer.py

if TYPE_CHECKING:
    from .scene import Scene

__all__ = [
    "BACKEND_CHOICES",
    "vec3_arg",
    "size_arg",
    "light_arg",
    "sun_arg",
    "output_arg",
    "crease_arg",
    "quality_arg",
    "positive_arg",
    "add_scene_options",
    "input_scene",
    "scene_from_args",
    "apply_overrides",
    "flags_named",
]


# -- argument types --------------------------------------------------------------------------------


def _floats(text: str, count: int, what: str) -> tuple:
    parts = text.replace(" ", "").split(",")
    try:
        values = tuple(float(p) for p in parts)
    except ValueError:
        values = ()
    if len(values) != count:
        raise argparse.ArgumentTypeError(f"expected {what} as {count} comma-separated numbers, got {text!r}")
    return values


def vec3_arg(text: str) -> tuple:
    return _floats(text, 3, "x,y,z")


def size_arg(text: str) -> tuple:
    try:
        w, h = (int(p) for p in text.lower().split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected WIDTHxHEIGHT such as 640x480, got {text!r}") from None
    if w <= 0 or h <= 0:
        raise argparse.ArgumentTypeError(f"expected positive sizes, got {text!r}")
    return w, h


def _light(text: str, kind, what: str):
    """``X,Y,Z[:R,G,B]`` as ``kind(vector, intensity)`` (white without a colour); `what` names
    the vector in errors."""
    vec, colon, color = text.partition(":")
    vector = _floats(vec, 3, what)
    if colon and not color.strip():
        raise argparse.ArgumentTypeError(f"expected a light colour r,g,b after ':', got {text!r}")
    intensity = _floats(color, 3, "a light colour r,g,b") if colon else (1.0, 1.0, 1.0)
    try:
        return kind(vector, intensity)
    except GlphongError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def light_arg(text: str):
    """``X,Y,Z[:R,G,B]``: a point light at X,Y,Z (world space)."""
    from .scene import PointLight

    return _light(text, PointLight, "a light position x,y,z")


def output_arg(text: str) -> str:
    """-o: a file name (not empty, not a folder) whose suffix names an image format."""
    from .images import image_format
    from .output_files import output_path

    try:
        output_path(text, "-o")
        image_format(text, "-o")
    except GlphongError as exc:
        raise argparse.ArgumentTypeError(str(exc).replace("-o: ", "", 1)) from None
    return text


def crease_arg(text: str) -> float | None:
    """--crease: degrees in [0, 180], or "off"."""
    if text.strip().lower() in ("off", "none"):
        return None
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not 0 <= value <= 180:
        raise argparse.ArgumentTypeError(f"expected an angle in degrees from 0 to 180, or off, got {text!r}")
    return value


def quality_arg(text: str) -> int:
    """--quality: a whole number from 1 to 100."""
    if not text.strip().isdigit() or not 1 <= int(text) <= 100:
        raise argparse.ArgumentTypeError(f"expected a whole number from 1 to 100, got {text!r}")
    return int(text)


def positive_arg(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not (value > 0 and math.isfinite(value)):
        raise argparse.ArgumentTypeError(f"expected a positive number, got {text!r}")
    return value


def sun_arg(text: str):
    """``X,Y,Z[:R,G,B]``: a directional light travelling along X,Y,Z (world space)."""
    from .scene import DirectionalLight

    return _light(text, DirectionalLight, "a light direction x,y,z")


def ortho_arg(text: str) -> float:
    """SIZE: the full height of an orthographic view in world units (> 0)."""
    try:
        value = float(text)
    except ValueError:
        value = float("nan")
    if not value > 0 or value == float("inf"):
        raise argparse.ArgumentTypeError(
            f"expected the view's height in world units (a number > 0), got {text!r}"
        )
    return value


def add_scene_options(p: argparse.ArgumentParser) -> None:
    """The flags that override what a scene input gives (shared by render, compare, ...)."""
    p.add_argument("--size", type=size_arg, metavar="WxH", help="image size in pixels")
    p.add_argument("--eye", type=vec3_arg, metavar="X,Y,Z", help="camera position")
    p.add_argument("--target", type=vec3_arg, metavar="X,Y,Z", help="point the camera looks at")
    p.add_argument("--up", type=vec3_arg, metavar="X,Y,Z", help="camera up direction")
    p.add_argument("--fov", type=float, metavar="DEG", help="vertical field of view in degrees")
    p.add_argument(
        "--light",
        type=light_arg,
        action="append",
        metavar="X,Y,Z[:R,G,B]",
        help="a point light (repeat for more); replaces the input's lights",
    )
    p.add_argument(
        "--sun",
        type=sun_arg,
        action="append",
        metavar="X,Y,Z[:R,G,B]",
        help="add a directional light travelling along X,Y,Z (repeat for more) to the "
        "input's lights, or to those --light gives",
    )
    p.add_argument(
        "--shadows",
        action="store_true",
        help="every light casts shadows (docs/conventions.md section 13)",
    )
    p.add_argument(
        "--ortho",
        type=ortho_arg,
        metavar="SIZE",
        help="an orthographic camera whose view is SIZE world units high (the same view "
        "direction; a mesh file's view centred on the model unless --eye or --target is given)",
    )
    p.add_argument(
        "--near", type=positive_arg, metavar="D", help="near clip distance (default: from the scene's bounds)"
    )
    p.add_argument(
        "--far", type=positive_arg, metavar="D", help="far clip distance (default: from the scene's bounds)"
    )
    for name in ("ka", "kd", "ks", "shininess"):
        p.add_argument(f"--{name}", type=float, help=f"material {name}")
    p.add_argument(
        "--color",
        type=vec3_arg,
        metavar="R,G,B",
        help="material colour in [0, 1], where the mesh has no vertex colours",
    )
    p.add_argument("--ambient", type=vec3_arg, metavar="R,G,B", help="ambient light intensity (Ia)")
    p.add_argument("--background", type=vec3_arg, metavar="R,G,B", help="background colour in [0, 1]")
    p.add_argument(
        "--crease",
        type=crease_arg,
        default=DEFAULT_CREASE,
        metavar="DEG|off",
        help="mesh files: split vertices where faces meet at more than DEG degrees, so "
        f"hard edges stay hard (default {DEFAULT_CREASE:g}; off: smooth everywhere)",
    )


#: The parameter each scene flag sets, as the library's messages name it ("fov_y: ...").
FLAG_PARAMETERS = {
    "size": ("width", "height"),
    "eye": ("eye",),
    "target": ("target",),
    "up": ("up",),
    "fov": ("fov_y",),
    "ortho": ("height_world",),
    "near": ("near",),
    "far": ("far",),
    "shaders": ("shader_dir",),
    "samples": ("samples",),
}


@contextmanager
def flags_named(args, flags: Sequence[str] = tuple(FLAG_PARAMETERS)) -> Iterator[None]:
    """A glphong error raised inside that begins with the parameter of one of `flags` the
    user gave ("fov_y: expected a value < 180, got 200") names the flag instead ("--fov:
    ..."; "--size (width): ..." where a flag sets several)."""
    try:
        yield
    except GlphongError as exc:
        message = str(exc)
        for flag in flags:
            params = FLAG_PARAMETERS[flag]
            if getattr(args, flag, None) is None:
                continue
            for param in params:
                if message.startswith(f"{param}:"):
                    named = f"--{flag}" if len(params) == 1 else f"--{flag} ({param})"
                    raise _same_kind(exc, named + message[len(param) :]) from exc
        raise


def _same_kind(exc: GlphongError, message: str) -> GlphongError:
    """An error of `exc`'s class holding `message` (a GlphongError where the class needs more)."""
    try:
        return type(exc)(message)
    except TypeError:
        return GlphongError(message)


def input_scene(args) -> tuple[Scene, str | None]:
    """(the scene of args.input, or the built-in model, with the override flags applied;
    the shading the input names, or None). A scene file is read once, mesh and all. An
    error a flag's value causes names the flag (`flags_named`)."""
    with flags_named(args):
        return _input_scene(args)


def _input_scene(args) -> tuple[Scene, str | None]:
    from .loader import load_scene

    shading = None
    if args.input is None:
        from .knot import default_scene

        scene = default_scene()
    elif str(args.input).lower().endswith(".toml"):
        from .scenefile import read_scene_file

        read = read_scene_file(args.input)
        scene, shading = read.scene, read.shading
    elif Path(args.input).suffix.lower() in MESH_SUFFIXES:
        from .mesh_files import mesh_file_scene

        # Framed (or seen from the file's camera) for the final size and field of view.
        width, height = getattr(args, "size", None) or (None, None)
        scene = mesh_file_scene(
            args.input,
            width,
            height,
            getattr(args, "crease", DEFAULT_CREASE),
            fov_y=getattr(args, "fov", None),
        )
        if getattr(args, "ortho", None) is not None and not (args.eye or args.target):
            scene = replace(scene, camera=_on_model_axis(scene))
    else:
        scene = load_scene(args.input, crease_angle=getattr(args, "crease", DEFAULT_CREASE))
    return apply_overrides(scene, args), shading


def _on_model_axis(scene):
    """A mesh file's camera moved sideways (the same view direction, up and distance) so that
    its axis passes through the model's centre: a glTF camera has no target, and an
    orthographic view of a model's size around its axis would otherwise cut off a model the
    perspective view saw off-centre."""
    import numpy as np

    from .framing import framing_sphere

    cam = scene.camera
    centre = framing_sphere(scene)[0]
    to_centre = centre - cam.target
    shift = to_centre - np.dot(to_centre, cam.forward) * cam.forward
    return replace(cam, eye=cam.eye + shift, target=cam.target + shift)


def scene_from_args(args) -> Scene:
    """The scene part of `input_scene`."""
    return input_scene(args)[0]


def apply_overrides(scene, args):
    """`scene` with the camera, lights, material and background flags of `args` applied."""
    cam = scene.camera
    changes = {}
    if getattr(args, "size", None):
        changes["width"], changes["height"] = args.size
        if cam.fov_x is not None:  # a pinhole camera: keep its vertical view, follow the new aspect
            changes["fov_x"] = None
    for flag, field in (
        ("eye", "eye"),
        ("target", "target"),
        ("up", "up"),
        ("fov", "fov_y"),
        ("near", "near"),
        ("far", "far"),
    ):
        value = getattr(args, flag, None)
        if value is not None:
            changes[field] = value
            if field == "fov_y":
                changes["fov_x"] = None
                changes["projection"] = "perspective"
    if getattr(args, "ortho", None) is not None:
        changes["projection"], changes["height_world"] = "orthographic", args.ortho
    if changes:
        cam = replace(cam, **changes)
    mat_changes = {
        k: getattr(args, k)
        for k in ("ka", "kd", "ks", "shininess", "color")
        if getattr(args, k, None) is not None
    }
    # Every --light replaces the input's lights; every --sun adds a light (to those or to --light's).
    points = tuple(getattr(args, "light", None) or ())
    lights = (points or tuple(scene.lights)) + tuple(getattr(args, "sun", None) or ())
    if getattr(args, "shadows", False):
        lights = with_shadows(lights)
    background = args.background if getattr(args, "background", None) else scene.background
    ambient = args.ambient if getattr(args, "ambient", None) else scene.ambient
    scene = replace(scene, camera=cam, lights=lights, background=background, ambient=ambient)
    return with_material_changes(scene, mat_changes) if mat_changes else scene


def with_shadows(lights: tuple) -> tuple:
    """`lights` with every light casting shadows (--shadows)."""
    return tuple(replace(x, shadow=True) for x in lights)


def with_material_changes(scene, changes: dict):
    """`scene` with the material fields in `changes` set on every object's material (a one-mesh
    scene's one object included)."""
    return replace(
        scene, objects=tuple(replace(o, material=replace(o.material, **changes)) for o in scene.objects)
    )
