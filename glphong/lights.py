"""The lights of the scene model (docs/conventions.md sections 9 and 13): point lights with
attenuation, spot lights, directional lights, in world space or fixed to the camera, and the
default camera-fixed rig."""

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


def _shadow(value) -> bool:
    if not isinstance(value, (bool, np.bool_)):
        raise InvalidValueError(f"shadow: expected True or False, got {value!r}")
    return bool(value)


def _range(value) -> float | None:
    return None if value is None else _v.real("light range", value, low=0, low_open=True)


def _direction(value) -> np.ndarray:
    """A light's direction as a unit vector (a zero vector is refused)."""
    d = _v.vec3("light direction", value)
    length = float(np.linalg.norm(d))
    if length == 0:
        raise InvalidValueError("light direction: expected a non-zero vector, got (0, 0, 0)")
    return d / length


def _attenuation(value) -> np.ndarray:
    att = _v.vec3("light attenuation", value)
    if np.any(att < 0) or not np.any(att > 0):
        raise InvalidValueError(f"light attenuation: expected (c, l, q) >= 0, not all 0, got {att.tolist()}")
    return att


@dataclass(frozen=True, eq=False)
class PointLight(_ValueEquality):
    """A point light (docs/conventions.md section 9): `position`, RGB `intensity` (a scalar means grey), and
    `attenuation` (c, l, q): the intensity at distance d is ``intensity / (c + l d + q d^2)``;
    the default (1, 0, 0) is none. space: "world" (default), or "camera": the position is in
    the camera's frame (x right, y up, looking along -z, origin at the eye), so the light
    moves with the camera. range: None (the default: everywhere), or the distance at which the
    light ends, its intensity also scaled by glTF's window ``clamp(1 - (d / range)^4, 0, 1)``
    (docs/conventions.md section 13). shadow: whether objects cast shadows from it (a cube of
    six shadow maps around it, docs/conventions.md section 13)."""

    position: Vec3
    intensity: Vec3 = (1.0, 1.0, 1.0)
    attenuation: Vec3 = (1.0, 0.0, 0.0)
    space: str = "world"
    range: float | None = None
    shadow: bool = False

    def __post_init__(self):
        object.__setattr__(self, "position", _v.vec3("light position", self.position))
        object.__setattr__(self, "intensity", _v.vec3("light intensity", self.intensity, nonnegative=True))
        object.__setattr__(self, "attenuation", _attenuation(self.attenuation))
        object.__setattr__(self, "space", _space(self.space))
        object.__setattr__(self, "range", _range(self.range))
        object.__setattr__(self, "shadow", _shadow(self.shadow))


@dataclass(frozen=True, eq=False)
class DirectionalLight(_ValueEquality):
    """A light at infinity whose light travels along `direction` (docs/conventions.md section 9: the vector to
    the light is ``-normalize(direction)`` for every point); RGB `intensity` (a scalar means
    grey). space: "world" (default) or "camera" (the direction is in the camera's frame).
    shadow: whether objects cast shadows from it (docs/conventions.md section 13: an
    orthographic shadow map fitted to the objects, `glphong.shadows`)."""

    direction: Vec3
    intensity: Vec3 = (1.0, 1.0, 1.0)
    space: str = "world"
    shadow: bool = False

    def __post_init__(self):
        object.__setattr__(self, "direction", _direction(self.direction))
        object.__setattr__(self, "intensity", _v.vec3("light intensity", self.intensity, nonnegative=True))
        object.__setattr__(self, "space", _space(self.space))
        object.__setattr__(self, "shadow", _shadow(self.shadow))


@dataclass(frozen=True, eq=False)
class SpotLight(_ValueEquality):
    """A spot light (docs/conventions.md section 13): a point light at `position` whose light
    travels along `direction` (the cone's axis) in a cone. `inner_cone` and `outer_cone` are
    half-angles in degrees, ``0 <= inner_cone < outer_cone <= 90`` (glTF KHR_lights_punctual's
    defaults: 0 and 45). Its terms are scaled by
    ``s = clamp((cos t - cos outer) / (cos inner - cos outer), 0, 1)^2``, t being the angle
    between the axis and the ray from the light to the point: full inside the inner cone, 0
    outside the outer one. RGB `intensity` (a scalar means grey) and `attenuation` (c, l, q)
    as a point light's; space: "world" (default) or "camera" (position and direction in the
    camera's frame); range: as a point light's; shadow: whether objects cast shadows from it
    (a perspective shadow map over the outer cone, docs/conventions.md section 13)."""

    position: Vec3
    direction: Vec3
    intensity: Vec3 = (1.0, 1.0, 1.0)
    inner_cone: float = 0.0
    outer_cone: float = 45.0
    attenuation: Vec3 = (1.0, 0.0, 0.0)
    space: str = "world"
    range: float | None = None
    shadow: bool = False

    def __post_init__(self):
        object.__setattr__(self, "position", _v.vec3("light position", self.position))
        object.__setattr__(self, "direction", _direction(self.direction))
        object.__setattr__(self, "intensity", _v.vec3("light intensity", self.intensity, nonnegative=True))
        outer = _v.real("outer_cone", self.outer_cone, low=0, high=90)
        inner = _v.real("inner_cone", self.inner_cone, low=0, high=90)
        if not inner < outer:
            raise InvalidValueError(
                f"inner_cone: expected less than outer_cone ({outer:g} degrees), got {inner:g}"
            )
        object.__setattr__(self, "inner_cone", inner)
        object.__setattr__(self, "outer_cone", outer)
        object.__setattr__(self, "attenuation", _attenuation(self.attenuation))
        object.__setattr__(self, "space", _space(self.space))
        object.__setattr__(self, "range", _range(self.range))
        object.__setattr__(self, "shadow", _shadow(self.shadow))

    def cone_cosines(self) -> tuple[float, float]:
        """(cos outer, cos inner) of the half-angles."""
        return float(np.cos(np.radians(self.outer_cone))), float(np.cos(np.radians(self.inner_cone)))


Light = Union[PointLight, SpotLight, DirectionalLight]


def default_lights() -> tuple[Light, ...]:
    """The rig that a scene without `lights` gets, and mesh files too: a key light from above
    right of the camera and a dimmer, cooler fill from the left, both fixed to the camera
    (directional, so they suit a model of any size and stay in front as the camera moves)."""
    return (
        DirectionalLight((-0.45, -0.55, -1.0), (0.85, 0.85, 0.8), space="camera"),
        DirectionalLight((0.9, -0.2, -0.5), (0.3, 0.32, 0.4), space="camera"),
    )
