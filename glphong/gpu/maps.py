"""What the GPU renderer adds for material maps and transparency (docs/conventions.md section
14): the features a draw group's programs are compiled for, the emissive, normal, specular and
shininess maps bound beside the colour texture with their uniforms, and the GL state of the
blend pass."""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager

from .resources import IDENTITY_UV_UNIFORM

#: The define of each kind of emission a group has (DrawGroup.emission; shaders/lighting.glsl).
EMISSION_FLAGS = {"none": "NO_EMISSION", "constant": "EMISSIVE", "textured": "EMISSIVE_TEXTURED"}
#: The define of each alpha mode (DrawGroup.alpha; shaders/lighting.glsl).
ALPHA_FLAGS = {"opaque": "ALPHA_OPAQUE", "mask": "ALPHA_MASK", "blend": "ALPHA_BLEND"}
#: Texture units: 0 is the colour texture (7 the shadow atlas, glphong.gpu.shadows).
EMISSIVE_UNIT, NORMAL_UNIT, SPECULAR_UNIT, SHININESS_UNIT = 1, 2, 3, 4
#: The uniforms set here from the scene (a caller's `uniforms` may not set them).
MAP_UNIFORMS = frozenset(
    {
        "u_emissive",
        "u_emissive_texture",
        "u_emissive_uv_transform",
        "u_opacity",
        "u_alpha_cutoff",
        "u_normal_texture",
        "u_normal_scale",
        "u_normal_uv_transform",
        "u_specular_texture",
        "u_specular_uv_transform",
        "u_shininess_texture",
        "u_shininess_uv_transform",
    }
)


def feature_flags(group) -> tuple[str, ...]:
    """The defines of a draw group's emission, alpha mode, normal, specular and shininess maps."""
    maps = (
        (("NORMAL_MAPPED",) if group.normal_mapped else ())
        + (("SPECULAR_MAPPED",) if group.specular_mapped else ())
        + (("SHININESS_MAPPED",) if group.shininess_mapped else ())
    )
    return (EMISSION_FLAGS[group.emission], ALPHA_FLAGS[group.alpha]) + maps


def bind_maps(textures, in_use: set, group, material) -> tuple:
    """(emissive, normal, specular, shininess): the uploaded maps the group draws with (None
    where it has none), bound to their texture units; `textures` is the renderer's texture cache."""
    emissive = normal = specular = shininess = None
    if group.emission == "textured":
        emissive = textures.get(material.emissive_texture, in_use)
        emissive.gl.use(location=EMISSIVE_UNIT)
    if group.normal_mapped:
        normal = textures.get(material.normal_texture, in_use)
        normal.gl.use(location=NORMAL_UNIT)
    if group.specular_mapped:
        specular = textures.get(material.specular_texture, in_use)
        specular.gl.use(location=SPECULAR_UNIT)
    if group.shininess_mapped:
        shininess = textures.get(material.shininess_texture, in_use)
        shininess.gl.use(location=SHININESS_UNIT)
    return emissive, normal, specular, shininess


def set_map_uniforms(state, material, emissive, normal, specular, shininess) -> None:
    """The material's emission, alpha, normal-, specular- and shininess-map uniforms (each
    written where it changed)."""
    state.set("u_emissive", tuple(material.emissive.tolist()))
    state.set("u_emissive_texture", EMISSIVE_UNIT)
    state.set("u_emissive_uv_transform", IDENTITY_UV_UNIFORM if emissive is None else emissive.uv_transform)
    state.set("u_opacity", float(material.opacity))
    state.set("u_alpha_cutoff", float(material.alpha_cutoff))
    state.set("u_normal_texture", NORMAL_UNIT)
    state.set("u_normal_scale", float(material.normal_scale))
    state.set("u_normal_uv_transform", IDENTITY_UV_UNIFORM if normal is None else normal.uv_transform)
    if specular is not None:  # only SPECULAR_MAPPED programs read these (and the next)
        state.set("u_specular_texture", SPECULAR_UNIT)
        state.set("u_specular_uv_transform", specular.uv_transform)
    if shininess is not None:
        state.set("u_shininess_texture", SHININESS_UNIT)
        state.set("u_shininess_uv_transform", shininess.uv_transform)


@contextmanager
def blending(ctx, target) -> Iterator[None]:
    """The blend pass's GL state: C = a C_src + (1 - a) C_dst, the alpha accumulating
    (a + (1 - a) a_dst = 1 - prod(1 - a)); depth tested, not written; the channels
    attachment (depth, normal, id) masked off, so it keeps the nearest opaque surface."""
    import moderngl

    fbo = target.draw if target is not None else None
    ctx.enable_only(ctx.DEPTH_TEST | ctx.BLEND)
    ctx.blend_func = (
        moderngl.SRC_ALPHA,
        moderngl.ONE_MINUS_SRC_ALPHA,
        moderngl.ONE,
        moderngl.ONE_MINUS_SRC_ALPHA,
    )
    if fbo is not None:
        fbo.depth_mask = False
        if target.channels:
            fbo.color_mask = [(True,) * 4, (False,) * 4]
    try:
        yield
    finally:
        if fbo is not None:
            fbo.depth_mask = True
            if target.channels:
                fbo.color_mask = [(True,) * 4] * 2
        ctx.enable_only(ctx.DEPTH_TEST)
