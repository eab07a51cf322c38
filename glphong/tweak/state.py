"""A tweak session's scene as the page sees it (camera, lights, objects and their materials,
slider ranges), and the scene edits the page makes."""

from __future__ import annotations

import io
import time
from collections.abc import Sequence
from dataclasses import replace
from typing import Any

import numpy as np

from ..errors import GlphongError
from ..lights import default_lights
from ..scene import Camera, DirectionalLight, Material, PointLight, Scene, SpotLight
from ..shadows import MAX_SHADOW_MAPS
from .protocol import MATERIAL_FIELDS, ProtocolError

#: The maps of a material the page lists (and shows at ``/map/OBJECT/NAME.png``).
MAP_NAMES = ("texture", "normal_texture", "emissive_texture", "specular_texture", "shininess_texture")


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
    """`scene` with lights the page's sliders can move: in world space, each of its kind (point,
    spot, directional). A scene lit by the camera-fixed default rig (a mesh file's) gets the
    world point lights of `framing.point_light_rig` around it instead; other camera-fixed
    lights are placed in the world where the starting camera puts them."""
    from ..framing import point_light_rig

    if all(light.space == "world" for light in scene.lights):
        return scene
    if scene.lights == default_lights():
        return replace(scene, lights=point_light_rig(scene))
    return replace(scene, lights=scene.world_lights())


def light_state(light) -> dict:
    """One light as the page sees it (the fields of `protocol.LIGHT_KINDS`)."""
    out: dict[str, Any] = {"type": "directional" if isinstance(light, DirectionalLight) else "point"}
    if isinstance(light, SpotLight):
        out["type"] = "spot"
    if not isinstance(light, DirectionalLight):
        out["position"] = _list(light.position)
    if not isinstance(light, PointLight):
        out["direction"] = _list(light.direction)
    if isinstance(light, SpotLight):
        out["inner_cone"], out["outer_cone"] = float(light.inner_cone), float(light.outer_cone)
    out["intensity"] = _list(light.intensity)
    out["shadow"] = bool(light.shadow)
    if not isinstance(light, DirectionalLight):
        out["attenuation"] = _list(light.attenuation)
        out["range"] = None if light.range is None else float(light.range)
    return out


def make_light(fields: dict):
    """The light of one validated ``lights`` entry (`protocol.light`); `GlphongError` for a
    value the scene model refuses."""
    kind = fields.get("type", "point")
    common = {"intensity": fields.get("intensity", (1.0, 1.0, 1.0)), "shadow": fields.get("shadow", False)}
    if kind == "directional":
        return DirectionalLight(fields["direction"], **common)
    common["attenuation"] = fields.get("attenuation", (1.0, 0.0, 0.0))
    common["range"] = fields.get("range")
    if kind == "spot":
        cones = {"inner_cone": fields["inner_cone"], "outer_cone": fields["outer_cone"]}
        return SpotLight(fields["position"], fields["direction"], **cones, **common)
    return PointLight(fields["position"], **common)


def _shadow_maps(lights) -> int:
    """Shadow maps `lights` need: six for a shadowed point light, one for a spot or sun."""
    return sum(6 if isinstance(x, PointLight) else 1 for x in lights if x.shadow)


def with_material(scene: Scene, index: int, material: Material) -> Scene:
    """`scene` with object `index` given `material`; the other objects are the same objects
    (their meshes and textures keep their identity, so nothing is sent or uploaded again)."""
    objects = list(scene.objects)
    objects[index] = replace(objects[index], material=material)
    return replace(scene, objects=tuple(objects))


def object_list(scene: Scene) -> list[dict]:
    """What the page's object list shows of each object: its name ("object N" when it has
    none), its mesh's vertex and triangle counts, its texture's size (or None), the sizes of its
    material's maps (`MAP_NAMES`, None for those it lacks), its material."""
    out = []
    for i, obj in enumerate(scene.objects):
        tex = obj.material.texture
        maps = {name: getattr(obj.material, name) for name in MAP_NAMES}
        out.append(
            {
                "name": obj.name or f"object {i + 1}",
                "vertices": int(len(obj.mesh.vertices)),
                "triangles": int(len(obj.mesh.faces)),
                "texture": [tex.width, tex.height] if tex is not None else None,
                "maps": {k: [m.width, m.height] if m is not None else None for k, m in maps.items()},
                "vertex_colors": obj.mesh.colors is not None,
                "material": material_state(obj.material),
            }
        )
    return out


#: The longest side of a map's thumbnail on the page, in pixels.
THUMBNAIL_SIDE = 128


def map_thumbnail(scene: Scene, index: int, name: str) -> bytes:
    """A PNG of map `name` (one of `MAP_NAMES`) of object `index`'s material, scaled down to
    at most `THUMBNAIL_SIDE` pixels a side (never up); `GlphongError` naming what is missing."""
    from PIL import Image

    if name not in MAP_NAMES:
        raise GlphongError(f"map: expected one of {', '.join(MAP_NAMES)}, got {name!r}")
    if not 0 <= index < len(scene.objects):
        raise GlphongError(f"object: expected an index from 0 to {len(scene.objects) - 1}, got {index}")
    texture = getattr(scene.objects[index].material, name)
    if texture is None:
        raise GlphongError(f"object {index} has no {name.replace('_', ' ')}")
    texels = np.rint(texture.rgba() * 255).astype(np.uint8)
    image = Image.fromarray(np.ascontiguousarray(texels if texture.has_alpha else texels[:, :, :3]))
    image.thumbnail((THUMBNAIL_SIDE, THUMBNAIL_SIDE))
    buf = io.BytesIO()
    image.save(buf, format="PNG")
    return buf.getvalue()


def material_state(mat: Material) -> dict:
    return {
        "ka": mat.ka,
        "kd": mat.kd,
        "ks": mat.ks,
        "shininess": mat.shininess,
        "color": _list(mat.color),
        "emissive": _list(mat.emissive),
        "opacity": float(mat.opacity),
        "alpha_mode": mat.alpha_mode,
        "alpha_cutoff": float(mat.alpha_cutoff),
    }


def scene_state(scene: Scene, shading: str, uniforms: dict, selected: int = 0) -> dict:
    """The one state as the page sees it; the material fields are those of object `selected`."""
    return {
        "shading": shading,
        "object": selected,
        **material_state(scene.objects[selected].material),
        "ambient": _list(scene.ambient),
        "background": _list(scene.background),
        "lights": [light_state(x) for x in scene.lights],
        "camera": camera_state(scene.camera),
        "uniforms": {k: (list(v) if isinstance(v, tuple) else v) for k, v in uniforms.items()},
    }


def scene_ranges(scene: Scene) -> dict:
    """Slider ranges that suit the scene's scale: light positions around the mesh (and its
    lights), material coefficients and intensities around their starting values."""
    centre, radius = scene.bounding_sphere()
    radius = max(radius, 1e-6)
    positions = np.array([x.position for x in scene.lights if hasattr(x, "position")]).reshape(-1, 3)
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
            lights = tuple(make_light(x) for x in msg["lights"])
            maps = _shadow_maps(lights)
            if maps > MAX_SHADOW_MAPS:
                raise ProtocolError(
                    f"lights: expected at most {MAX_SHADOW_MAPS} shadow maps (a shadowed point light "
                    f"takes six, a spot or directional light one), got {maps}",
                    seq,
                )
            changes["lights"] = lights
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
