"""glTF's metallic-roughness as Phong, checked against glTF's own BRDF (issue 19, rough edges):
the specification's Lambert plus GGX (height-correlated Smith visibility, Schlick's Fresnel),
which glTF viewers draw, on a sphere under one light, for metals, dielectrics and in between."""

from __future__ import annotations

import numpy as np
import pytest

from glphong.readers.materials import phong_from_pbr

rng = np.random.default_rng(0)
_u = rng.uniform(-1, 1, (12000, 2))
_u = _u[(_u**2).sum(1) < 1]
#: Normals of the visible half of a sphere seen along -z (the eye direction V is +z).
NORMALS = np.c_[_u, np.sqrt(1 - (_u**2).sum(1))]
VIEW = np.array([0.0, 0.0, 1.0])
LIGHTS = [np.array([np.sin(t), 0.3 * np.sin(t), np.cos(t)]) for t in np.radians([0, 25, 50])]
LIGHTS = [light / np.linalg.norm(light) for light in LIGHTS]


def gltf_brdf(metallic, roughness, to_light):
    """The radiance glTF's BRDF gives a white base colour lit by a unit light, times pi (so
    that a white Lambertian surface gives N.L, as Phong's kd = 1 does)."""
    n, v, light = NORMALS, VIEW, to_light
    a = roughness**2
    nl, nv = n @ light, n[:, 2]
    h = (light + v) / np.linalg.norm(light + v)
    f0 = 0.04 * (1 - metallic) + metallic
    fresnel = f0 + (1 - f0) * (1 - v @ h) ** 5
    d = a * a / (np.pi * ((n @ h) ** 2 * (a * a - 1) + 1) ** 2)
    vis = 0.5 / (
        nl * np.sqrt(nv**2 * (1 - a * a) + a * a) + nv * np.sqrt(nl**2 * (1 - a * a) + a * a) + 1e-12
    )
    value = nl * ((1 - fresnel) * (1 - metallic) + np.pi * fresnel * d * vis)
    return np.clip(np.where(nl > 0, value, 0.0), 0, 1)


def phong(material, to_light):
    """docs/conventions.md section 1 for a white colour, one unit light, no ambient."""
    n = NORMALS
    nl = n @ to_light
    r = 2 * nl[:, None] * n - to_light
    spec = np.clip(r @ VIEW, 0, None) ** material.shininess
    return np.clip(np.where(nl > 0, material.kd * nl + material.ks * spec, 0.0), 0, 1)


@pytest.mark.parametrize("metallic", [0.0, 0.5, 1.0])
@pytest.mark.parametrize("roughness", [0.2, 0.35, 0.5, 0.7, 1.0])
def test_the_rule_looks_like_the_gltf_brdf(metallic, roughness):
    material = phong_from_pbr((1, 1, 1), metallic, roughness)
    ours = np.concatenate([phong(material, light) for light in LIGHTS])
    theirs = np.concatenate([gltf_brdf(metallic, roughness, light) for light in LIGHTS])
    rms = float(np.sqrt(np.mean((ours - theirs) ** 2)))
    assert rms < 0.1, rms  # the rule of earlier releases: 0.11 to 0.33 for every metal here
    assert abs(ours.mean() - theirs.mean()) < 0.05


def test_a_metal_shines_in_its_colour_and_reflects_little_diffusely():
    metal = phong_from_pbr((1.0, 0.8, 0.2), metallic=1.0, roughness=0.4)
    plastic = phong_from_pbr((1.0, 0.8, 0.2), metallic=0.0, roughness=0.4)
    assert metal.kd < 0.1 < 0.9 < plastic.kd
    assert metal.ks > 1 and metal.ks > 20 * plastic.ks
    assert metal.color.tolist() == [1.0, 0.8, 0.2]  # the colour tints the highlight (section 1)
    assert metal.shininess == plastic.shininess
