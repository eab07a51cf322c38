"""The names of the GL uniform types, as `GPURenderer.program_uniforms` reports them."""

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
