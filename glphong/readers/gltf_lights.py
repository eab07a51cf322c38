"""The lights of a glTF file: the ``KHR_lights_punctual`` extension (docs/conventions.md section
13). Point, spot and directional lights placed on nodes: a light sits at its node's world
position, and a spot or directional light shines along the node's -Z axis (the node's world
matrix applied to (0, 0, -1)); its RGB intensity is ``color`` times ``intensity``; point and
spot lights fall off with the inverse square of the distance (attenuation (0, 0, 1)) and end
at ``range`` where one is given; a spot's ``innerConeAngle`` and ``outerConeAngle`` (radians,
half-angles; glTF's defaults 0 and pi/4) are its cones."""

from __future__ import annotations

import math
import numbers

import numpy as np

from ..errors import GlphongError
from ..lights import DirectionalLight, Light, PointLight, SpotLight
from .gltf_nodes import GltfError, node_worlds

EXTENSION = "KHR_lights_punctual"


#: The light types of the extension that glphong draws.
LIGHT_TYPES = ("point", "spot", "directional")


def file_lights(header: dict) -> tuple[tuple[Light, ...] | None, list[str]]:
    """(lights, unknown): the lights that the default scene's nodes place, in node order (None
    where no node places a light: the file has none), and a note for each light of a type
    glphong does not know ("lights[2] 'laser' of type 'area'"), which is left out. A light that
    is not well formed (a colour of other than three numbers, a negative intensity, cones out
    of order) raises `GltfError` naming it."""
    extensions = header.get("extensions")
    spec = extensions.get(EXTENSION) if isinstance(extensions, dict) else None
    if not isinstance(spec, dict):
        return None, []
    defined = spec.get("lights", [])
    if not isinstance(defined, list):
        raise GltfError(f"extensions.{EXTENSION}.lights: expected an array of light objects")
    nodes = header.get("nodes", [])
    placed: list[tuple[int, int]] = []  # (node, light)
    for i, node in enumerate(nodes if isinstance(nodes, list) else []):
        ext = node.get("extensions") if isinstance(node, dict) else None
        ref = ext.get(EXTENSION) if isinstance(ext, dict) else None
        if ref is None:
            continue
        index = ref.get("light") if isinstance(ref, dict) else None
        if isinstance(index, bool) or not isinstance(index, int) or not 0 <= index < len(defined):
            raise GltfError(
                f"nodes[{i}].extensions.{EXTENSION}.light: light {index!r} does not exist "
                f"(the file defines {len(defined)})"
            )
        placed.append((i, index))
    if not placed:
        return None, []
    worlds = node_worlds(header)
    lights: list[Light] = []
    unknown: list[str] = []
    for i, index in placed:
        if i not in worlds:
            continue  # a node outside the default scene
        light = defined[index]
        where = f"extensions.{EXTENSION}.lights[{index}]"
        if not isinstance(light, dict):
            raise GltfError(f"{where}: expected a light object")
        kind = light.get("type")
        if kind not in LIGHT_TYPES:
            name = light.get("name")
            unknown.append(f"lights[{index}]{f' {name!r}' if name is not None else ''} of type {kind!r}")
            continue
        try:
            lights.append(_light(light, kind, worlds[i], where))
        except GlphongError as exc:
            raise GltfError(f"{where} (on node {i}): {exc}") from None
    return tuple(lights), unknown


def _light(light: dict, kind: str, world: np.ndarray, where: str) -> Light:
    color = light.get("color", [1.0, 1.0, 1.0])
    if not (isinstance(color, list) and len(color) == 3 and all(_is_number(c) for c in color)):
        raise GltfError(f"{where}.color: expected 3 numbers, got {color!r}")
    strength = _number(light.get("intensity", 1.0), f"{where}.intensity", low=0.0)
    intensity = np.asarray(color, dtype=np.float64) * strength
    if not np.all(np.isfinite(world)):
        raise GltfError(f"{where}: its node's transform is not finite")
    axis = world[:3, :3] @ np.array([0.0, 0.0, -1.0])
    if kind == "directional":
        return DirectionalLight(axis, intensity)
    position = world[:3, 3]
    reach = light.get("range")
    if reach is not None:
        reach = _number(reach, f"{where}.range", low=0.0)
        if reach == 0:
            raise GltfError(f"{where}.range: expected a number > 0, got 0")
    if kind == "point":
        return PointLight(position, intensity, (0.0, 0.0, 1.0), range=reach)
    cone = light.get("spot", {})
    if not isinstance(cone, dict):
        raise GltfError(f"{where}.spot: expected an object with innerConeAngle and outerConeAngle")
    outer = _number(cone.get("outerConeAngle", math.pi / 4), f"{where}.spot.outerConeAngle", low=0.0)
    inner = _number(cone.get("innerConeAngle", 0.0), f"{where}.spot.innerConeAngle", low=0.0)
    if outer == 0 or outer > math.pi / 2 + 1e-9:
        raise GltfError(f"{where}.spot.outerConeAngle: expected a number in (0, pi/2], got {outer!r}")
    if inner > outer:
        raise GltfError(
            f"{where}.spot.innerConeAngle: expected at most outerConeAngle ({outer!r}), got {inner!r}"
        )
    outer_deg = min(math.degrees(outer), 90.0)
    # A hard edge (inner equal to outer, as a spot of no blend is written) keeps a ramp of
    # 1e-4 degrees: the formula divides by cos inner - cos outer.
    inner_deg = min(math.degrees(inner), outer_deg - 1e-4)
    return SpotLight(position, axis, intensity, inner_deg, outer_deg, (0.0, 0.0, 1.0), range=reach)


def _is_number(value) -> bool:
    return isinstance(value, numbers.Real) and not isinstance(value, bool) and math.isfinite(value)


def _number(value, where: str, low: float) -> float:
    if not _is_number(value) or value < low:
        raise GltfError(f"{where}: expected a number >= {low:g}, got {value!r}")
    return float(value)
