"""The built-in model: a trefoil-knot tube, generated (deterministic, no file needed).

It shows what the shading modes do: curvature in every direction, a colour that varies along
the tube, and tight highlights. The tessellation is deliberately moderate (14 sides around the
tube): fine enough for smooth silhouettes, coarse enough that Gouraud shading visibly smears
the highlights that Phong shading keeps sharp, which is the point of the seed's demo.
"""

from __future__ import annotations

import functools

import numpy as np

from .scene import Mesh, Scene


@functools.lru_cache(maxsize=4)
def trefoil_mesh(segments: int = 120, sides: int = 14, tube: float = 0.5) -> Mesh:
    """A closed tube of radius `tube` around a trefoil knot: segments * sides * 2 triangles,
    counter-clockwise from outside, coloured by position along the knot. The knot's strands
    pass 1.21 apart at the closest, so a tube thinner than 0.6 never meets itself."""
    t = np.linspace(0.0, 2 * np.pi, segments, endpoint=False)

    def curve(t):
        return np.stack(
            [np.sin(t) + 2 * np.sin(2 * t), np.cos(t) - 2 * np.cos(2 * t), -np.sin(3 * t)], axis=-1
        )

    centre = curve(t)
    tangent = curve(t + 1e-4) - curve(t - 1e-4)
    tangent /= np.linalg.norm(tangent, axis=1, keepdims=True)
    # A rotation-minimising frame would twist; a fixed reference axis is smooth for this knot.
    ref = np.array([0.0, 0.0, 1.0])
    normal = np.cross(tangent, ref)
    normal /= np.linalg.norm(normal, axis=1, keepdims=True)
    binormal = np.cross(tangent, normal)
    phi = np.linspace(0.0, 2 * np.pi, sides, endpoint=False)
    ring = np.cos(phi)[None, :, None] * normal[:, None, :] + np.sin(phi)[None, :, None] * binormal[:, None, :]
    vertices = (centre[:, None, :] + tube * ring).reshape(-1, 3)
    i = np.arange(segments)[:, None]
    j = np.arange(sides)[None, :]
    a = i * sides + j
    b = ((i + 1) % segments) * sides + j
    c = ((i + 1) % segments) * sides + (j + 1) % sides
    d = i * sides + (j + 1) % sides
    faces = np.concatenate([np.stack([a, b, c], -1).reshape(-1, 3), np.stack([a, c, d], -1).reshape(-1, 3)])
    # Orient outward: the face normal should point away from the tube's centre line.
    fn = np.cross(
        vertices[faces[:, 1]] - vertices[faces[:, 0]], vertices[faces[:, 2]] - vertices[faces[:, 0]]
    )
    outward = vertices[faces[:, 0]] - np.repeat(centre, sides, axis=0)[faces[:, 0]]
    if np.mean(np.einsum("ij,ij->i", fn, outward)) < 0:
        faces = faces[:, ::-1]
    hue = np.repeat(t / (2 * np.pi), sides)
    colors = np.stack(
        [
            0.55 + 0.4 * np.cos(2 * np.pi * hue),
            0.55 + 0.4 * np.cos(2 * np.pi * (hue - 1 / 3)),
            0.55 + 0.4 * np.cos(2 * np.pi * (hue - 2 / 3)),
        ],
        axis=1,
    )
    return Mesh(vertices, faces, colors=np.clip(colors, 0, 1))


def default_scene(width: int = 512, height: int = 512) -> Scene:
    """The built-in model, framed, lit by the world point-light rig around it
    (`glphong.framing.point_light_rig`: the course's kind of lights, so that the course demo draws
    it too) and a glossy material; the ambient light and the grey background are chosen so
    that each lighting term alone (the demo's ambient-only and specular-only pictures) still
    reads."""
    from dataclasses import replace

    from .framing import framed_scene, point_light_rig
    from .scene import Material

    scene = framed_scene(
        trefoil_mesh(), width, height, material=Material(ka=0.35, kd=0.75, ks=0.8, shininess=40.0)
    )
    return replace(
        scene,
        lights=point_light_rig(scene),
        ambient=(0.4, 0.4, 0.4),
        background=(0.28, 0.28, 0.32),
    )


def course_dict(width: int = 512, height: int = 512) -> dict:
    """`default_scene` in the course's layout (docs/conventions.md section 7, the keys of ``h3.npy``):
    ``course_files.course_dict`` of it. ``course_files.course_scene`` of it frames the model as
    `default_scene` does."""
    from .course_files import course_dict as scene_course_dict

    return scene_course_dict(default_scene(width, height))
