"""Scenes the benchmarks share: the course scene when present, else generated stand-ins."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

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
    lights = (
        glphong.PointLight((0, 10000, 0), (1, 1, 1)),
        glphong.PointLight((1000, 1000, 0), (1, 0, 0)),
        glphong.PointLight((0, 1000, 1000), (0, 0, 1)),
    )
    return glphong.Scene(mesh, cam, lights, glphong.Material(0.1, 0.8, 1.0, 1.0), (0.2, 0.2, 0.2), (1, 1, 1))


def course_or_generated(path: str | None = None, size: str | None = None) -> tuple[glphong.Scene, str]:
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
    mesh = glphong.Mesh(v * bump[:, None], np.asarray(sphere.faces), colors=np.clip(0.5 + 0.45 * v, 0, 1))
    cam = glphong.Camera((0.8, 0.6, 3.0), (0, 0, 0), (0, 1, 0), fov_y=40, width=width, height=height)
    lights = (glphong.PointLight((3, 3, 3), (0.9, 0.9, 0.9)), glphong.PointLight((-3, 1, 2), (0.3, 0.3, 0.4)))
    return glphong.Scene(mesh, cam, lights, glphong.Material(ks=0.5, shininess=40))


def many_lights(n: int = 64, width: int = 512, height: int = 512) -> glphong.Scene:
    """The course-sized stand-in lit by `n` coloured lights on a ring."""
    base = generated_like_course(width=width, height=height)
    rng = np.random.default_rng(0)
    angles = np.linspace(0, 2 * np.pi, n, endpoint=False)
    lights = tuple(
        glphong.PointLight(
            (3000 * np.cos(a), 2000 * np.sin(3 * a), 3000 * np.sin(a) + 2000), rng.uniform(0, 2.0 / n**0.5, 3)
        )
        for a in angles
    )
    return replace(base, lights=lights)


def save_course_npy(scene: glphong.Scene, path: Path) -> None:
    """Write `scene` as a course-format .npy (docs/conventions.md section 7), for cold-start runs
    without ../shared."""
    try:
        from glphong.course_files import course_dict
    except ImportError:  # builds before glphong.io was split
        from glphong.io import course_dict

    np.save(path, course_dict(scene), allow_pickle=True)


def _placements(count: int, mesh: glphong.Mesh, spacing: float, seed: int = 0):
    """`count` transforms on a square grid of cells `spacing` apart, each rotated at random."""
    from glphong.transforms import rotate, translate

    rng = np.random.default_rng(seed)
    side = int(np.ceil(np.sqrt(count)))
    out = []
    for k in range(count):
        i, j = divmod(k, side)
        offset = ((j - (side - 1) / 2) * spacing, (i - (side - 1) / 2) * spacing, 0.0)
        out.append(translate(offset) @ rotate(float(rng.uniform(0, 360)), rng.normal(size=3)))
    return out


def objects_and_their_union(
    count: int, triangles: int, distinct_meshes: bool, width: int = 512, height: int = 512
) -> tuple[glphong.Scene, glphong.Scene]:
    """(a scene of `count` objects of about `triangles` triangles each, one scene holding a
    single mesh of the same world triangles): the same pixels covered, the same lights and
    material. distinct_meshes: every object its own Mesh (else one Mesh placed `count` times)."""
    import trimesh

    sub = 0
    while 20 * 4 ** (sub + 1) <= triangles:
        sub += 1
    base = trimesh.creation.icosphere(sub)
    faces = np.asarray(base.faces)[:triangles]
    verts = np.asarray(base.vertices) * 0.45
    transforms = _placements(count, None, 1.0)
    shared = glphong.Mesh(verts, faces)
    meshes = [glphong.Mesh(verts, faces) if distinct_meshes else shared for _ in range(count)]
    mat = glphong.Material(color=(0.8, 0.6, 0.4), ks=0.5, shininess=32)
    objects = [glphong.Object(m, mat, t) for m, t in zip(meshes, transforms)]
    world = np.concatenate([verts @ t[:3, :3].T + t[:3, 3] for t in transforms])
    union = glphong.Mesh(
        world,
        np.concatenate([faces + k * len(verts) for k in range(count)]),
        normals=np.concatenate([shared.normals @ t[:3, :3].T for t in transforms]),
    )
    side = int(np.ceil(np.sqrt(count)))
    cam = glphong.Camera((0, 0, 1.35 * side + 2), (0, 0, 0), (0, 1, 0), fov_y=40, width=width, height=height)
    lights = (
        glphong.PointLight((side, side, 2 * side), (0.9, 0.9, 0.9)),
        glphong.DirectionalLight((0.3, 0.2, -1), (0.3, 0.3, 0.4)),
    )
    return (
        glphong.Scene(objects, cam, lights, ambient=(0.2, 0.2, 0.2)),
        glphong.Scene(union, cam, lights, mat, ambient=(0.2, 0.2, 0.2)),
    )


def textured(scene: glphong.Scene, size: int = 512) -> glphong.Scene:
    """`scene` (one mesh) with a size x size texture projected on it along z (uv from x, y)."""
    mesh = scene.mesh
    lo, hi = mesh.bounds
    uv = (mesh.vertices[:, :2] - lo[:2]) / (hi[:2] - lo[:2]) * 3
    y, x = np.mgrid[0:size, 0:size] / size
    image = np.stack([0.6 + 0.4 * np.sin(40 * x), 0.6 + 0.4 * np.cos(30 * y), 0.5 + 0.5 * x * y], -1)
    tex = glphong.Texture((np.clip(image, 0, 1) * 255).astype(np.uint8))
    mesh_uv = glphong.Mesh(mesh.vertices, mesh.faces, mesh.colors, mesh.normals, uv=uv)
    return replace(scene, mesh=mesh_uv, material=replace(scene.material, texture=tex))


def bumps_normal_map(size: int = 512, bumps: int = 12, height: float = 0.6) -> np.ndarray:
    """(size, size, 3) uint8 tangent-space normal map ((n + 1) / 2 * 255, row 0 on top) of a
    field of round bumps, `bumps` a side, the slope up to about `height`: what a baked map of
    rivets or pebbles looks like, flat (128, 128, 255) between them."""
    y, x = np.mgrid[0:size, 0:size] / size
    # v runs up the picture: row 0 is v = 1.
    u, v = x, 1 - y
    fu, fv = (u * bumps) % 1 - 0.5, (v * bumps) % 1 - 0.5
    r2 = (fu * fu + fv * fv) / 0.16
    inside = r2 < 1
    # h = height (1 - r2)^2 inside a bump: its gradient along u and v (in cells).
    k = np.where(inside, -4 * height * (1 - r2) / 0.16, 0.0)
    n = np.stack([-k * fu, -k * fv, np.ones_like(fu)], -1)
    n /= np.linalg.norm(n, axis=-1, keepdims=True)
    return np.rint((n + 1) / 2 * 255).astype(np.uint8)


def normal_mapped(scene: glphong.Scene, size: int = 512, mipmaps: bool = True) -> glphong.Scene:
    """`textured(scene)` with a size x size bump normal map (`bumps_normal_map`) at the same uv."""
    base = textured(scene)
    normal = glphong.Texture(bumps_normal_map(size), mipmaps=mipmaps)
    return replace(base, material=replace(base.material, normal_texture=normal))


MAP_KEYS = ("texture", "normal_texture", "emissive_texture", "specular_texture", "shininess_texture")


def _remade_maps(scene: glphong.Scene, remake) -> glphong.Scene:
    """`scene` (one material) with each of its material's textures replaced by `remake(tex)`."""
    mat = scene.material
    changes = {key: remake(getattr(mat, key)) for key in MAP_KEYS if getattr(mat, key, None) is not None}
    return replace(scene, material=replace(mat, **changes))


def without_mipmaps(scene: glphong.Scene) -> glphong.Scene:
    """`scene` (one material) with each of its material's textures made again with mipmaps=False
    (the same images, sampled bilinearly from level 0)."""
    return _remade_maps(
        scene, lambda tex: glphong.Texture(tex.image, tex.wrap, mipmaps=False, uv_transform=tex.uv_transform)
    )


def float_texels(scene: glphong.Scene) -> glphong.Scene:
    """`scene` (one material) with each of its material's uint8 textures made again as float32
    texels (value / 255: the same colours), as an array a program computed would give them."""
    return _remade_maps(
        scene,
        lambda tex: glphong.Texture(
            (tex.image / 255).astype(np.float32), tex.wrap, tex.mipmaps, uv_transform=tex.uv_transform
        ),
    )
