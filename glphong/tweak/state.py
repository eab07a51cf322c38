"""A tweak session's scene as the page sees it (camera, lights, objects and their materials,
slider ranges), and the scene edits the page makes."""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import replace
from typing import Any

import numpy as np

from ..errors import GlphongError
from ..scene import Camera, Material, PointLight, Scene
from .protocol import ProtocolError

#: The material fields of a ``set`` message: they apply to the selected object's material.
MATERIAL_FIELDS = ("ka", "kd", "ks", "shininess", "color")


def value_range(values: Sequence[float], floor: float = 1.0) -> tuple[float, float]:
    """[0, hi] covering `values` twice over, at least [0, floor]."""
    return 0.0, float(max(floor, 2.0 * max([abs(float(v)) for v in values] or [0.0])))


def _list(v) -> list[float]:
    return [float(x) for x in np.asarray(v, dtype=float).ravel()]


def camera_state(cam: Camera) -> dict:
    return {
        "eye": _list(cam.eye),
        "target": _list(cam.target),
        "up": _list(cam.up),
        "fov_y": float(cam.fov_y),
        "width": cam.width,
        "height": cam.height,
    }


def page_lights(scene: Scene) -> Scene:
    """`scene` with lights the page's sliders can move: world point lights. A scene lit by
    other kinds (a mesh file's camera-fixed directional rig) gets the world rig around it."""
    from ..framing import point_light_rig

    if all(isinstance(light, PointLight) and light.space == "world" for light in scene.lights):
        return scene
    return replace(scene, lights=point_light_rig(scene))


def _point_lights(scene: Scene) -> list[PointLight]:
    """The scene's lights, all point lights on a page's scene (`page_lights` makes them so)."""
    return [light for light in scene.lights if isinstance(light, PointLight)]


def with_material(scene: Scene, index: int, material: Material) -> Scene:
    """`scene` with object `index` given `material`; the other objects are the same objects
    (their meshes and textures keep their identity, so nothing is sent or uploaded again)."""
    objects = list(scene.objects)
    objects[index] = replace(objects[index], material=material)
    return replace(scene, objects=tuple(objects))


def object_list(scene: Scene) -> list[dict]:
    """What the page's object list shows of each object: its name ("object N" when it has
    none), its mesh's vertex and triangle counts, its texture's size (or None), its material."""
    out = []
    for i, obj in enumerate(scene.objects):
        tex = obj.material.texture
        out.append(
            {
                "name": obj.name or f"object {i + 1}",
                "vertices": int(len(obj.mesh.vertices)),
                "triangles": int(len(obj.mesh.faces)),
                "texture": [tex.width, tex.height] if tex is not None else None,
                "vertex_colors": obj.mesh.colors is not None,
                "material": material_state(obj.material),
            }
        )
    return out


def material_state(mat: Material) -> dict:
    return {
        "ka": mat.ka,
        "kd": mat.kd,
        "ks": mat.ks,
        "shininess": mat.shininess,
        "color": _list(mat.color),
    }


def scene_state(scene: Scene, shading: str, uniforms: dict, selected: int = 0) -> dict:
    """The one state as the page sees it; the material fields are those of object `selected`."""
    return {
        "shading": shading,
        "object": selected,
        **material_state(scene.objects[selected].material),
        "ambient": _list(scene.ambient),
        "background": _list(scene.background),
        "lights": [
            {"position": _list(x.position), "intensity": _list(x.intensity)} for x in _point_lights(scene)
        ],
        "camera": camera_state(scene.camera),
        "uniforms": {k: (list(v) if isinstance(v, tuple) else v) for k, v in uniforms.items()},
    }


def scene_ranges(scene: Scene) -> dict:
    """Slider ranges that suit the scene's scale: light positions around the mesh (and its
    lights), material coefficients and intensities around their starting values."""
    centre, radius = scene.bounding_sphere()
    radius = max(radius, 1e-6)
    positions = np.array([x.position for x in _point_lights(scene)]).reshape(-1, 3)
    lo = np.minimum(centre - 4 * radius, positions.min(0) if len(positions) else np.inf)
    hi = np.maximum(centre + 4 * radius, positions.max(0) if len(positions) else -np.inf)
    intensities = [v for x in scene.lights for v in x.intensity]
    mats = [obj.material for obj in scene.objects]
    return {
        "position": [[float(a), float(b)] for a, b in zip(lo, hi)],
        "centre": _list(centre),
        "radius": float(radius),
        "ka": value_range([m.ka for m in mats]),
        "kd": value_range([m.kd for m in mats]),
        "ks": value_range([m.ks for m in mats]),
        "shininess": value_range([m.shininess for m in mats], 256.0),
        "intensity": [0.0, max(1.0, *intensities)],
        "ambient": [0.0, max(1.0, *_list(scene.ambient))],
    }


def apply_set(
    scene: Scene, shading: str, selected: int, shadings: list[str], max_lights: int, msg: dict
) -> tuple[Scene, str, int]:
    """(scene, shading, selected object) after a validated ``set`` message `msg`; raises
    `ProtocolError` (with the message's seq) for a value the scene refuses."""
    seq = msg.get("seq")
    if "object" in msg:
        count = len(scene.objects)
        if msg["object"] >= count:
            raise ProtocolError(
                f"object: expected an index from 0 to {count - 1} (the scene holds {count} "
                f"object{'s' if count != 1 else ''}), got {msg['object']}",
                seq,
            )
        selected = msg["object"]
    if "shading" in msg:
        if msg["shading"] not in shadings:
            raise ProtocolError(
                f"shading: expected one of {', '.join(map(repr, shadings))}, got {msg['shading']!r}",
                seq,
            )
        shading = msg["shading"]
    try:
        changes: dict[str, Any] = {}
        mat = {k: msg[k] for k in MATERIAL_FIELDS if k in msg}
        if mat:
            scene = with_material(scene, selected, replace(scene.objects[selected].material, **mat))
        for name in ("ambient", "background"):
            if name in msg:
                changes[name] = msg[name]
        if "lights" in msg:
            if len(msg["lights"]) > max_lights:
                raise ProtocolError(
                    f"lights: the tweak page draws at most {max_lights} lights, got {len(msg['lights'])}",
                    seq,
                )
            changes["lights"] = tuple(PointLight(x["position"], x["intensity"]) for x in msg["lights"])
        if "camera" in msg:
            changes["camera"] = replace(scene.camera, **msg["camera"])
        return (replace(scene, **changes) if changes else scene), shading, selected
    except ProtocolError:
        raise
    except GlphongError as exc:
        raise ProtocolError(str(exc), seq) from None


class PageClock:
    """The page's u_time: seconds that run while playing and stand still while paused."""

    def __init__(self) -> None:
        self.playing = False
        self._base = 0.0
        self._start = time.monotonic()

    def now(self) -> float:
        return self._base + (time.monotonic() - self._start if self.playing else 0.0)

    def play(self, playing: bool) -> None:
        if playing != self.playing:
            self._base, self._start, self.playing = self.now(), time.monotonic(), playing

    def set(self, value: float) -> None:
        self._base, self._start = float(value), time.monotonic()
