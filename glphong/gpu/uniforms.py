"""The uniforms of glphong's programs: those it sets from the scene (which a caller's
`uniforms` may not set), a caller's own checked and set, the names of the GL uniform types as
`GPURenderer.program_uniforms` reports them, and the check of a frame's light count against the
uniform space of the context."""

from __future__ import annotations

import numpy as np

from ..errors import InvalidValueError
from ..lights import SpotLight
from .maps import MAP_UNIFORMS
from .resources import ProgramState
from .shadows import SHADOW_UNIFORMS

#: Uniforms glphong sets from the scene (a caller's `uniforms` may not set them).
BUILTIN_UNIFORMS = (
    frozenset(
        {
            "u_mvp",
            "u_view_projection",
            "u_eye",
            "u_view_dir",
            "u_orthographic",
            "u_light_pos",
            "u_light_intensity",
            "u_light_attenuation",
            "u_spot_axis",
            "u_spot_scale",
            "u_light_range",
            "u_ambient",
            "u_ka",
            "u_kd",
            "u_ks",
            "u_shininess",
            "u_has_colors",
            "u_base_color",
            "u_two_sided",
            "u_has_texture",
            "u_texture",
            "u_uv_transform",
        }
    )
    | MAP_UNIFORMS
)
BUILTIN_UNIFORMS |= SHADOW_UNIFORMS  # the shadow lookup's (gpu/shadows.py)


GL_TYPE_NAMES = {
    0x1406: "float",
    0x1404: "int",
    0x1405: "uint",
    0x8B56: "bool",
    0x8B50: "vec2",
    0x8B51: "vec3",
    0x8B52: "vec4",
    0x8B53: "ivec2",
    0x8B54: "ivec3",
    0x8B55: "ivec4",
    0x8B5A: "mat2",
    0x8B5B: "mat3",
    0x8B5C: "mat4",
    0x8B67: "mat3x2",
}


def check_light_count(lights, max_lights: int) -> None:
    """A one-line error where `lights` need more uniform space than the context has (a spot
    light's cone takes about the space of another light)."""
    slots = len(lights) + sum(isinstance(light, SpotLight) for light in lights)
    if slots > max_lights:
        raise InvalidValueError(
            f"lights: expected at most {max_lights} lights (a spot light counting "
            f"as two) for this GL context, got {len(lights)} taking {slots}"
        )


def caller_uniforms(uniforms: dict | None) -> dict:
    """A caller's `uniforms` as moderngl packs them; a one-line error for one glphong sets."""
    if not uniforms:
        return {}
    taken = sorted(set(uniforms) & BUILTIN_UNIFORMS)
    if taken:
        raise InvalidValueError(
            f"uniforms: {', '.join(map(repr, taken))} are set from the scene "
            f"by glphong; change the scene instead"
        )
    # The caller's values: moderngl packs them for each uniform's own type.
    return {
        k: tuple(np.ravel(v).tolist()) if isinstance(v, (np.ndarray, list)) else v
        for k, v in uniforms.items()
    }


def set_caller_uniform(state: ProgramState, name: str, value) -> None:
    """Set a caller's uniform on `state` (skipped where the program has none of that name); a
    one-line error naming it where its value does not fit its type."""
    member = state.members.get(name)
    if member is None:  # optimised away, or not used by this mode
        return
    try:
        state.set(name, value)
    except Exception as exc:  # struct.error, TypeError: the caller's value
        state.values.pop(name, None)
        kind = GL_TYPE_NAMES.get(int(getattr(member, "gl_type", 0)), "its type")
        raise InvalidValueError(
            f"uniforms[{name!r}]: expected a value for a {kind} uniform, got {value!r} ({exc})"
        ) from None
