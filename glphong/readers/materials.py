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


def phong_from_pbr(
    base_color: Sequence[float] = (1.0, 1.0, 1.0),
    metallic: float = 1.0,
    roughness: float = 1.0,
    *,
    texture: Texture | None = None,
    double_sided: bool = False,
) -> Material:
    """A glTF metallic-roughness material as Phong (glTF's defaults: metallic 1, roughness 1):

    - color = baseColorFactor's RGB (its alpha is not used), texture = baseColorTexture;
    - kd = 1 - metallic / 2: a metal reflects less diffusely;
    - ks = 0.8 (1 - roughness) (0.25 + 0.75 metallic): smooth surfaces shine, metals most;
    - shininess = 2 / roughness^4 - 2 (the Phong exponent of a GGX lobe of width roughness^2),
      clipped to [1, 1000];
    - ka = 0.1; two_sided = doubleSided.
    """
    m = float(np.clip(metallic, 0.0, 1.0))
    r = float(np.clip(roughness, 0.0, 1.0))
    shininess = MAX_SHININESS if r == 0 else float(np.clip(2.0 / r**4 - 2.0, 1.0, MAX_SHININESS))
    color = np.clip(np.asarray(base_color, dtype=np.float64).ravel()[:3], 0.0, 1.0)
    return Material(
        ka=PBR_AMBIENT,
        kd=1.0 - 0.5 * m,
        ks=0.8 * (1.0 - r) * (0.25 + 0.75 * m),
        shininess=shininess,
        color=tuple(color.tolist()),
        texture=texture,
        two_sided=bool(double_sided),
    )


def phong_from_mtl(
    ka: Sequence[float] | None = None,
    kd: Sequence[float] | None = None,
    ks: Sequence[float] | None = None,
    ns: float | None = None,
    *,
    illum: int | None = None,
    texture: Texture | None = None,
) -> Material:
    """An MTL material (colours Ka, Kd, Ks; exponent Ns; illum) as Phong:

    - color = Kd (default 0.8 grey), and kd = 1, so the diffuse term is Kd as MTL means it;
    - ka = |Ka| / |Kd|, clipped to [0, 1] (ambient Ka = ka * color up to its hue); 0.1 without Ka;
    - ks = mean(Ks) (the colour tints the highlight too: docs/conventions.md section 1); 0 without Ks, or with
      illum 0 or 1 (the MTL modes without a highlight);
    - shininess = Ns clipped to [1, 1000] (32 without Ns); texture = map_Kd (times Kd, as MTL);
    - two_sided = True: OBJ carries no such flag (docs/conventions.md section 9).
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
    return Material(
        ka=ambient,
        kd=1.0,
        ks=specular,
        shininess=shininess,
        color=tuple(color.tolist()),
        texture=texture,
        two_sided=True,
    )
