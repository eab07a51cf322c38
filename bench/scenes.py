"""Scenes the benchmarks share: the course scene when present, else generated stand-ins."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path
from typing import Optional, Tuple

import numpy as np

import glphong

COURSE = Path(__file__).resolve().parent.parent.parent / "shared" / "data" / "h3.npy"


def generated_like_course(n_triangles: int = 10_000, width: int = 512, height: int = 512) -> glphong.Scene:
    """A bumpy coloured sphere of about `n_triangles`, 3 lights, framed like the course scene."""
    import trimesh

    sub = 0
    while 20 * 4 ** (sub + 1) <= n_triangles * 1.3:
        sub += 1
    sphere = trimesh.creation.icosphere(sub)
    v = np.asarray(sphere.vertices)
    bump = 1 + 0.08 * np.sin(7 * v[:, 0]) * np.sin(5 * v[:, 1]) * np.sin(6 * v[:, 2])
    v = v * bump[:, None] * 1000
    faces = np.asarray(sphere.faces)[:n_triangles]
    colors = 0.5 + 0.4 * np.abs(np.asarray(sphere.vertices))
    mesh = glphong.Mesh(v, faces, colors=np.clip(colors, 0, 1))
    cam = glphong.Camera.pinhole((0, 0, 15000), (0, 0, 0), (0, 1, 0), 70, 15, 15, width, height)
    lights = (glphong.PointLight((0, 10000, 0), (1, 1, 1)), glphong.PointLight((1000, 1000, 0), (1, 0, 0)),
              glphong.PointLight((0, 1000, 1000), (0, 0, 1)))
    return glphong.Scene(mesh, cam, lights, glphong.Material(0.1, 0.8, 1.0, 1.0), (0.2, 0.2, 0.2), (1, 1, 1))


def course_or_generated(path: Optional[str] = None, size: Optional[str] = None) -> Tuple[glphong.Scene, str]:
    if path:
        scene, name = glphong.load_scene(path), Path(path).name
    elif COURSE.is_file():
        scene, name = glphong.load_scene(COURSE), "course h3.npy"
    else:
        scene, name = generated_like_course(), "generated 10k-triangle stand-in (no ../shared)"
    if size:
        w, h = (int(x) for x in size.lower().split("x"))
        scene = replace(scene, camera=replace(scene.camera, width=w, height=h))
    return scene, name


def million_triangles(width: int = 1920, height: int = 1080) -> glphong.Scene:
    """About 1.3M triangles: an icosphere of 8 subdivisions (1,310,720 faces), bumpy, coloured."""
    import trimesh

    sphere = trimesh.creation.icosphere(8)
    v = np.asarray(sphere.vertices)
    bump = 1 + 0.05 * np.sin(23 * v[:, 0]) * np.sin(19 * v[:, 1]) * np.sin(17 * v[:, 2])
    mesh = glphong.Mesh(v * bump[:, None], np.asarray(sphere.faces),
                        colors=np.clip(0.5 + 0.45 * v, 0, 1))
    cam = glphong.Camera((0.8, 0.6, 3.0), (0, 0, 0), (0, 1, 0), fov_y=40, width=width, height=height)
    lights = (glphong.PointLight((3, 3, 3), (0.9, 0.9, 0.9)), glphong.PointLight((-3, 1, 2), (0.3, 0.3, 0.4)))
    return glphong.Scene(mesh, cam, lights, glphong.Material(ks=0.5, shininess=40))


def many_lights(n: int = 64, width: int = 512, height: int = 512) -> glphong.Scene:
    """The course-sized stand-in lit by `n` coloured lights on a ring."""
    base = generated_like_course(width=width, height=height)
    rng = np.random.default_rng(0)
    angles = np.linspace(0, 2 * np.pi, n, endpoint=False)
    lights = tuple(glphong.PointLight((3000 * np.cos(a), 2000 * np.sin(3 * a), 3000 * np.sin(a) + 2000),
                                      rng.uniform(0, 2.0 / n ** 0.5, 3)) for a in angles)
    return replace(base, lights=lights)


def save_course_npy(scene: glphong.Scene, path: Path) -> None:
    """Write `scene` as a course-format .npy (CONVENTIONS 7), for cold-start runs without ../shared."""
    from glphong.io import course_dict

    np.save(path, course_dict(scene), allow_pickle=True)
