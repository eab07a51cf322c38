"""The two rules that turn a file's material into a Phong `Material` (README, "Scenes of objects").

glTF's metallic-roughness (`phong_from_pbr`) and OBJ's MTL (`phong_from_mtl`) describe a surface
with more than the Phong model of docs/conventions.md section 1 holds (one colour ``c`` that multiplies every
term, scalar ``ka, kd, ks``, exponent ``n``); each rule is one simple, documented mapping.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from ..scene import Material, Texture

#: The Phong exponents the rules give, at most (a mirror-smooth surface).
MAX_SHININESS = 1000.0
#: The ambient coefficient of a glTF material (glTF has no ambient term).
PBR_AMBIENT = 0.1
#: glTF's reflectance at normal incidence of a dielectric (metallic 0).
PBR_DIELECTRIC_F0 = 0.04
#: The largest ks the glTF rule gives (past it a highlight's core is white either way).
MAX_PBR_SPECULAR = 16.0


def phong_from_pbr(
    base_color: Sequence[float] = (1.0, 1.0, 1.0),
    metallic: float = 1.0,
    roughness: float = 1.0,
    *,
    texture: Texture | None = None,
    double_sided: bool = False,
    emissive: Sequence[float] = (0.0, 0.0, 0.0),
    emissive_texture: Texture | None = None,
    alpha_mode: str = "OPAQUE",
    alpha_cutoff: float = 0.5,
    normal_texture: Texture | None = None,
    normal_scale: float = 1.0,
) -> Material:
    """A glTF metallic-roughness material as Phong (glTF's defaults: metallic 1, roughness 1),
    fitted to glTF's own BRDF (the specification's Lambert plus GGX with Schlick's Fresnel,
    which glTF viewers draw) under one light: a metal has little diffuse reflection and a
    highlight of its base colour, a dielectric the base colour's diffuse and a faint highlight.
    With m = metallic, r = roughness (each clipped to [0, 1]) and f0 = 0.04 (1 - m) + m (the
    reflectance at normal incidence, relative to the base colour):

    - color = baseColorFactor's RGB, texture = baseColorTexture;
    - kd = (1 - m)^2 + 0.4 m r^2: a dielectric's diffuse is its base colour, a metal's is
      what a rough metal's wide lobe looks like (none when smooth);
    - shininess = 1 / r^3, clipped to [1, 1000] (the width of the GGX lobe of roughness r);
    - ks = 0.6 f0 (1 - r) (shininess + 2), at most 16: the lobe's peak, so a smooth metal
      shines brightly in its own colour, a rough one hardly at all;
    - ka = 0.1; two_sided = doubleSided;
    - emissive = emissiveFactor (clipped to [0, 1]), emissive_texture = emissiveTexture;
    - opacity = baseColorFactor's alpha, alpha_mode = alphaMode in lower case ("opaque",
      "mask", "blend"; another name is "opaque"), alpha_cutoff = alphaCutoff;
    - normal_texture = normalTexture, normal_scale = its scale.
    """
    m = float(np.clip(metallic, 0.0, 1.0))
    r = float(np.clip(roughness, 0.0, 1.0))
    shininess = MAX_SHININESS if r == 0 else float(np.clip(r**-3, 1.0, MAX_SHININESS))
    f0 = PBR_DIELECTRIC_F0 * (1.0 - m) + m
    factor = np.clip(np.asarray(base_color, dtype=np.float64).ravel(), 0.0, 1.0)
    color = factor[:3]
    mode = str(alpha_mode).lower()
    return Material(
        ka=PBR_AMBIENT,
        kd=(1.0 - m) ** 2 + 0.4 * m * r * r,
        ks=min(MAX_PBR_SPECULAR, 0.6 * f0 * (1.0 - r) * (shininess + 2.0)),
        shininess=shininess,
        color=tuple(color.tolist()),
        texture=texture,
        two_sided=bool(double_sided),
        emissive=tuple(np.clip(np.asarray(emissive, dtype=np.float64).ravel()[:3], 0.0, 1.0).tolist()),
        emissive_texture=emissive_texture,
        opacity=float(factor[3]) if len(factor) > 3 else 1.0,
        alpha_mode=mode if mode in ("mask", "blend") else "opaque",
        alpha_cutoff=float(np.clip(alpha_cutoff, 0.0, 1.0)),
        normal_texture=normal_texture,
        normal_scale=float(normal_scale),
    )


def phong_from_mtl(
    ka: Sequence[float] | None = None,
    kd: Sequence[float] | None = None,
    ks: Sequence[float] | None = None,
    ns: float | None = None,
    *,
    illum: int | None = None,
    texture: Texture | None = None,
    ke: Sequence[float] | None = None,
    emissive_texture: Texture | None = None,
    d: float | None = None,
    tr: float | None = None,
    normal_texture: Texture | None = None,
    normal_scale: float = 1.0,
    specular_texture: Texture | None = None,
    shininess_texture: Texture | None = None,
) -> Material:
    """An MTL material (colours Ka, Kd, Ks; exponent Ns; illum) as Phong:

    - color = Kd (default 0.8 grey), and kd = 1, so the diffuse term is Kd as MTL means it;
    - ka = |Ka| / |Kd|, clipped to [0, 1] (ambient Ka = ka * color up to its hue); 0.1 without Ka;
    - ks = mean(Ks) (the colour tints the highlight too: docs/conventions.md section 1); 0 without Ks, or with
      illum 0 or 1 (the MTL modes without a highlight);
    - shininess = Ns clipped to [1, 1000] (32 without Ns); texture = map_Kd (times Kd, as MTL);
    - two_sided = True: OBJ carries no such flag (docs/conventions.md section 9);
    - emissive = Ke clipped to [0, 1] (black without), emissive_texture = map_Ke;
    - opacity = d, or 1 - Tr without d (clipped to [0, 1]); below 1 the material blends
      (alpha_mode "blend"), else it is opaque;
    - normal_texture = norm, or map_Bump / bump (read as a tangent-space normal map, as
      exporters write one), normal_scale = its -bm option;
    - specular_texture = map_Ks (ks times the mean of its texel's RGB, so it scales mean(Ks)),
      shininess_texture = map_Ns (the exponent times the mean of its texel's RGB).
    """
    color = np.clip(np.asarray(kd if kd is not None else (0.8, 0.8, 0.8), dtype=np.float64), 0.0, 1.0)
    if ka is None:
        ambient = 0.1
    else:
        norm = float(np.linalg.norm(color))
        ambient = (
            float(np.clip(np.linalg.norm(np.asarray(ka, dtype=np.float64)) / norm, 0.0, 1.0))
            if norm > 0
            else 0.0
        )
    specular = 0.0 if ks is None or illum in (0, 1) else float(np.clip(np.mean(ks), 0.0, None))
    shininess = 32.0 if ns is None else float(np.clip(ns, 1.0, MAX_SHININESS))
    opacity = float(np.clip(d if d is not None else (1.0 - tr if tr is not None else 1.0), 0.0, 1.0))
    return Material(
        ka=ambient,
        kd=1.0,
        ks=specular,
        shininess=shininess,
        color=tuple(color.tolist()),
        texture=texture,
        two_sided=True,
        emissive=(0.0, 0.0, 0.0)
        if ke is None
        else tuple(np.clip(np.asarray(ke, np.float64), 0.0, 1.0).tolist()),
        emissive_texture=emissive_texture,
        opacity=opacity,
        alpha_mode="blend" if opacity < 1 else "opaque",
        normal_texture=normal_texture,
        normal_scale=float(normal_scale),
        specular_texture=specular_texture,
        shininess_texture=shininess_texture,
    )
