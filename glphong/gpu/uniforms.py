"""The names of the GL uniform types, as `GPURenderer.program_uniforms` reports them, and the
check of a frame's light count against the uniform space of the context."""

from ..errors import InvalidValueError
from ..lights import SpotLight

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
