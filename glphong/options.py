"""The options the scene commands share (render, compare, demo, tweak, watch): argument
types, the flags that override what a scene input gives, and reading that input.

Below every command module (`glphong.cli` and the modules that register sub-commands import
it; it imports none of them).
"""

from __future__ import annotations

import argparse
from dataclasses import replace
from typing import TYPE_CHECKING

from .errors import GlphongError
from .renderer import BACKENDS as BACKEND_CHOICES  # one list, in renderer.py

if TYPE_CHECKING:
    from .scene import Scene

__all__ = [
    "BACKEND_CHOICES",
    "vec3_arg",
    "size_arg",
    "light_arg",
    "sun_arg",
    "add_scene_options",
    "input_scene",
    "scene_from_args",
    "apply_overrides",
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


def light_arg(text: str):
    from .scene import PointLight

    pos, _, color = text.partition(":")
    position = _floats(pos, 3, "a light position x,y,z")
    intensity = _floats(color, 3, "a light colour r,g,b") if color else (1.0, 1.0, 1.0)
    try:
        return PointLight(position, intensity)
    except GlphongError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def sun_arg(text: str):
    """``X,Y,Z[:R,G,B]``: a directional light travelling along X,Y,Z (world space)."""
    from .scene import DirectionalLight

    direction, _, color = text.partition(":")
    vector = _floats(direction, 3, "a light direction x,y,z")
    intensity = _floats(color, 3, "a light colour r,g,b") if color else (1.0, 1.0, 1.0)
    try:
        return DirectionalLight(vector, intensity)
    except GlphongError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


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
        help="a directional light travelling along X,Y,Z (repeat for more); with "
        "--light, the lights given replace the input's",
    )
    p.add_argument(
        "--ortho",
        type=ortho_arg,
        metavar="SIZE",
        help="an orthographic camera whose view is SIZE world units high (same eye and target)",
    )
    for name in ("ka", "kd", "ks", "shininess"):
        p.add_argument(f"--{name}", type=float, help=f"material {name}")
    p.add_argument("--background", type=vec3_arg, metavar="R,G,B", help="background colour in [0, 1]")


def input_scene(args) -> tuple[Scene, str | None]:
    """(the scene of args.input, or the built-in model, with the override flags applied;
    the shading the input names, or None). A scene file is read once, mesh and all."""
    from .loader import load_scene

    shading = None
    if args.input is None:
        from .model import default_scene

        scene = default_scene()
    elif str(args.input).lower().endswith(".toml"):
        from .scenefile import read_scene_file

        read = read_scene_file(args.input)
        scene, shading = read.scene, read.shading
    else:
        scene = load_scene(args.input)
    return apply_overrides(scene, args), shading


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
    for flag, field in (("eye", "eye"), ("target", "target"), ("up", "up"), ("fov", "fov_y")):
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
        k: getattr(args, k) for k in ("ka", "kd", "ks", "shininess") if getattr(args, k, None) is not None
    }
    given = tuple(getattr(args, "light", None) or ()) + tuple(getattr(args, "sun", None) or ())
    lights = given if given else scene.lights
    background = args.background if getattr(args, "background", None) else scene.background
    scene = replace(scene, camera=cam, lights=lights, background=background)
    return with_material_changes(scene, mat_changes) if mat_changes else scene


def with_material_changes(scene, changes: dict):
    """`scene` with the material fields in `changes` set: the scene's material for a one-mesh
    scene, every object's material for a scene of objects."""
    from .scene import _implicit

    if len(scene.objects) == 1 and _implicit(scene.objects[0]):
        return replace(scene, material=replace(scene.material, **changes))
    return replace(
        scene, objects=tuple(replace(o, material=replace(o.material, **changes)) for o in scene.objects)
    )
