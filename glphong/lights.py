"""The lights of the scene model (docs/conventions.md section 9): point lights with attenuation and
directional lights, in world space or fixed to the camera, and the default camera-fixed rig."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Union

import numpy as np

from . import validate as _v
from .errors import InvalidValueError
from .value_types import Vec3, _ValueEquality

LIGHT_SPACES = ("world", "camera")


def _space(value) -> str:
    return _v.choice("light space", value, LIGHT_SPACES)


@dataclass(frozen=True, eq=False)
class PointLight(_ValueEquality):
    """A point light (docs/conventions.md section 9): `position`, RGB `intensity` (a scalar means grey), and
    `attenuation` (c, l, q): the intensity at distance d is ``intensity / (c + l d + q d^2)``;
    the default (1, 0, 0) is none. space: "world" (default), or "camera": the position is in
    the camera's frame (x right, y up, looking along -z, origin at the eye), so the light
    moves with the camera."""

    position: Vec3
    intensity: Vec3 = (1.0, 1.0, 1.0)
    attenuation: Vec3 = (1.0, 0.0, 0.0)
    space: str = "world"

    def __post_init__(self):
        object.__setattr__(self, "position", _v.vec3("light position", self.position))
        object.__setattr__(self, "intensity", _v.vec3("light intensity", self.intensity, nonnegative=True))
        att = _v.vec3("light attenuation", self.attenuation)
        if np.any(att < 0) or not np.any(att > 0):
            raise InvalidValueError(
                f"light attenuation: expected (c, l, q) >= 0, not all 0, got {att.tolist()}"
            )
        object.__setattr__(self, "attenuation", att)
        object.__setattr__(self, "space", _space(self.space))


@dataclass(frozen=True, eq=False)
class DirectionalLight(_ValueEquality):
    """A light at infinity whose light travels along `direction` (docs/conventions.md section 9: the vector to
    the light is ``-normalize(direction)`` for every point); RGB `intensity` (a scalar means
    grey). space: "world" (default) or "camera" (the direction is in the camera's frame)."""

    direction: Vec3
    intensity: Vec3 = (1.0, 1.0, 1.0)
    space: str = "world"

    def __post_init__(self):
        d = _v.vec3("light direction", self.direction)
        length = float(np.linalg.norm(d))
        if length == 0:
            raise InvalidValueError("light direction: expected a non-zero vector, got (0, 0, 0)")
        object.__setattr__(self, "direction", d / length)
        object.__setattr__(self, "intensity", _v.vec3("light intensity", self.intensity, nonnegative=True))
        object.__setattr__(self, "space", _space(self.space))


Light = Union[PointLight, DirectionalLight]


def default_lights() -> tuple[Light, ...]:
    """The rig that a scene without `lights` gets, and mesh files too: a key light from above
    right of the camera and a dimmer, cooler fill from the left, both fixed to the camera
    (directional, so they suit a model of any size and stay in front as the camera moves)."""
    return (
        DirectionalLight((-0.45, -0.55, -1.0), (0.85, 0.85, 0.8), space="camera"),
        DirectionalLight((0.9, -0.2, -0.5), (0.3, 0.32, 0.4), space="camera"),
    )
