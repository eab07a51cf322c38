"""Hostile mesh, scene and texture files (issue 20 items 3, 6, 8 and 9; issue 19 items 7 and 8):
each one made here, each ending in a picture, a one-line `GlphongError` naming the file, or
a one-line `SceneFileWarning`; never a traceback, a hang or gigabytes of memory."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap
import warnings

import numpy as np
import pytest
from PIL import Image

import glphong
from glphong.mesh_files import load_objects

from support.hostile import (
    ROOT,
    chain_nodes,
    glb_bytes,
    obj_text,
    ply_text,
    png_bytes,
    run_python,
    triangle_header,
    write_gltf,
)

needs_fifo = pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="this platform has no os.mkfifo")


def one_line_error(excinfo, *parts: str) -> str:
    text = str(excinfo.value)
    assert "\n" not in text, text
    for part in parts:
        assert part in text, text
    return text


def file_warnings(caught) -> list[str]:
    found = [str(w.message) for w in caught if issubclass(w.category, glphong.SceneFileWarning)]
    assert all("\n" not in m for m in found), found
    return found


def load_warning(path, **kw) -> tuple[object, list[str]]:
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        result = glphong.load_scene(path, **kw)
    return result, file_warnings(caught)


# -- files a mesh file names: read by one rule, warned about on one line (issue 20 items 6, 8, 9;
#    issue 19 item 7) --------------------------------------------------------------------------


@needs_fifo
@pytest.mark.parametrize("which", ["mtllib", "map_Kd", "stdin"])
def test_an_obj_naming_a_fifo_or_stdin_does_not_block(tmp_path, which):
    fifo = tmp_path / "pipe"
    os.mkfifo(fifo)
    if which == "mtllib":
        (tmp_path / "m.obj").write_text(obj_text("pipe"))
    else:
        (tmp_path / "m.mtl").write_text(
            f"newmtl paint\nmap_Kd {'pipe' if which == 'map_Kd' else '/dev/stdin'}\n"
        )
        (tmp_path / "m.obj").write_text(obj_text("m.mtl"))
    code = textwrap.dedent(
        f"""
        import warnings, glphong
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            scene = glphong.load_scene({str(tmp_path / "m.obj")!r})
        print(len(scene.objects))
        for w in caught:
            print(w.category.__name__, w.message)
        """
    )
    read_end, write_end = os.pipe()  # stdin stays open and empty: reading it would block
    try:
        r = run_python(code, timeout=30, stdin=read_end)
    except subprocess.TimeoutExpired:
        pytest.fail(f"loading an OBJ whose {which} names a FIFO or /dev/stdin blocked")
    finally:
        os.close(read_end)
        os.close(write_end)
    assert r.returncode == 0, r.stderr
    lines = r.stdout.splitlines()
    assert lines[0] == "1" and len(lines) == 2, r.stdout
    reason = "outside the folder" if which == "stdin" else "not a regular file"
    assert lines[1].startswith("SceneFileWarning") and reason in lines[1], lines


@pytest.mark.parametrize("where", ["parent", "absolute"])
def test_an_obj_texture_outside_its_folder_is_not_read_and_is_warned_about(tmp_path, where):
    Image.new("RGB", (2, 2), (0, 255, 0)).save(tmp_path / "green.png")
    (tmp_path / "model").mkdir()
    name = "../green.png" if where == "parent" else str(tmp_path / "green.png")
    (tmp_path / "model" / "m.mtl").write_text(f"newmtl paint\nKd 1 1 1\nmap_Kd {name}\n")
    (tmp_path / "model" / "m.obj").write_text(obj_text("m.mtl"))
    scene, found = load_warning(tmp_path / "model" / "m.obj")
    assert scene.material.texture is None
    assert len(found) == 1 and "m.obj" in found[0] and "outside the folder" in found[0], found


def test_a_texture_in_the_obj_folder_is_still_read(tmp_path):
    (tmp_path / "tex").mkdir()
    Image.new("RGB", (2, 2), (0, 255, 0)).save(tmp_path / "tex" / "green.png")
    (tmp_path / "m.mtl").write_text("newmtl paint\nKd 1 1 1\nmap_Kd tex/green.png\n")
    (tmp_path / "m.obj").write_text(obj_text("m.mtl"))
    scene, found = load_warning(tmp_path / "m.obj")
    assert found == [] and scene.material.texture is not None


def test_the_cli_prints_a_files_warnings_once_on_one_line(tmp_path):
    (tmp_path / "m.obj").write_text(obj_text("nosuch.mtl"))
    r = subprocess.run(
        [sys.executable, "-m", "glphong", "render", str(tmp_path / "m.obj"), "-o", str(tmp_path / "m.png")]
        + ["--backend", "cpu", "--size", "32x32"],
        capture_output=True,
        text=True,
        timeout=120,
        cwd=ROOT,
    )
    assert r.returncode == 0, r.stderr
    lines = r.stderr.splitlines()
    assert len(lines) == 1, r.stderr
    assert lines[0].startswith("glphong render: warning: ") and "'nosuch.mtl' not found" in lines[0]


@pytest.mark.parametrize(
    "faces, expected",
    [([[0, 1, 7]], "face 0 uses vertex 7"), ([[0, 1, 2], [0, -1, 2]], "face 1 uses vertex -1")],
)
def test_a_ply_face_index_out_of_range_is_a_one_line_error(tmp_path, faces, expected):
    path = tmp_path / "bad.ply"
    path.write_text(ply_text([[0, 0, 0], [1, 0, 0], [0, 1, 0]], faces))
    with pytest.raises(glphong.SceneFileError) as excinfo:
        glphong.load_scene(path)
    one_line_error(excinfo, "bad.ply", expected, "indices 0 to 2")


def test_an_obj_face_index_0_is_an_index_error_not_a_degenerate_face(tmp_path):
    path = tmp_path / "zero.obj"
    path.write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 0 1 2\n")
    with pytest.raises(glphong.SceneFileError) as excinfo:
        glphong.load_scene(path)
    text = one_line_error(excinfo, "zero.obj", "line 4", "face index 0", "start at 1")
    assert "degenerate" not in text


# -- issue 20 item 3: 16-bit PNG textures, bombs ---------------------------------------------


def test_a_16_bit_png_texture_keeps_memory_in_proportion_to_its_texels(tmp_path):
    """A 6000 x 6000 16-bit PNG (70 KB): the texture is 108 MB of uint8 RGB texels, and
    loading it peaks near the decoded image plus those (was 1.96 GB: float64, repeated to RGB)."""
    png = tmp_path / "deep.png"
    png.write_bytes(png_bytes(6000, 6000, depth=16, colour=0))
    code = textwrap.dedent(
        f"""
        import resource
        from PIL import Image
        from glphong.readers.meshes import texture_from_image
        before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
        with Image.open({str(png)!r}) as im:
            tex = texture_from_image(im)
        after = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
        print(tex.image.dtype, tex.image.shape, (after - before) // 1024)
        """
    )
    r = run_python(code, timeout=120)
    assert r.returncode == 0, r.stderr
    dtype, *shape, peak_mb = r.stdout.replace("(", "").replace(")", "").replace(",", "").split()
    assert dtype == "uint8" and shape == ["6000", "6000", "3"]
    # decoded 16-bit image 72 MB + texels 108 MB + bands; 400 MB leaves room, 1.9 GB does not
    assert int(peak_mb) < 400, f"loading the texture peaked at {peak_mb} MB"


def test_16_bit_texels_are_rounded_to_8_bits():
    from glphong.readers.meshes import texture_from_image

    values = np.array([[0, 128, 129, 257 * 100], [65535, 65407, 65408, 1]], np.uint16)
    tex = texture_from_image(Image.fromarray(values))
    assert tex.image.dtype == np.uint8 and tex.image.shape == (2, 4, 3)
    np.testing.assert_array_equal(tex.image[..., 0], np.rint(values / 257).astype(np.uint8))
    assert np.all(tex.image[..., 0] == tex.image[..., 2])


def test_a_texture_bomb_in_a_scene_file_is_a_one_line_error_naming_both_files(tmp_path):
    (tmp_path / "bomb.png").write_bytes(png_bytes(30000, 30000, rows=1))  # 140 bytes
    (tmp_path / "tri.obj").write_text(obj_text(material=None))
    scene = tmp_path / "s.toml"
    scene.write_text('mesh = "tri.obj"\n[material]\ntexture = "bomb.png"\n')
    with pytest.raises(glphong.SceneFileError) as excinfo:
        glphong.load_scene(scene)
    one_line_error(excinfo, "s.toml", "material.texture", "bomb.png", "too large")


def test_a_texture_over_the_side_limit_is_refused_from_its_header(tmp_path):
    from glphong.readers.meshes import texture_from_image

    (tmp_path / "wide.png").write_bytes(png_bytes(40000, 2, rows=1))
    with Image.open(tmp_path / "wide.png") as im:
        with pytest.raises(glphong.InvalidValueError, match="sides of at most 32768, got 40000x2"):
            texture_from_image(im)
        assert im.tile  # still to be decoded: the size came from the header


# -- scene files (issue 20 items 6, 8, 9; issue 19 item 7) -----------------------------------


def test_a_toml_nested_100k_deep_is_a_one_line_error(tmp_path):
    path = tmp_path / "deep.toml"
    path.write_text("a = " + "[" * 100_000 + "]" * 100_000 + "\n")
    with pytest.raises(glphong.SceneFileError) as excinfo:
        glphong.load_scene(path)
    one_line_error(excinfo, "deep.toml", "nested too deeply")


@needs_fifo
def test_a_scene_file_texture_naming_a_fifo_is_refused_unopened(tmp_path):
    os.mkfifo(tmp_path / "pipe.png")
    (tmp_path / "tri.obj").write_text(obj_text(material=None))
    path = tmp_path / "s.toml"
    path.write_text('mesh = "tri.obj"\n[material]\ntexture = "pipe.png"\n')
    with pytest.raises(glphong.SceneFileError) as excinfo:
        glphong.load_scene(path)
    one_line_error(excinfo, "s.toml", "material.texture", "pipe.png", "is not a regular file")


def test_a_toml_texture_on_a_mesh_without_uv_is_warned_about(tmp_path):
    Image.new("RGB", (2, 2), (0, 255, 0)).save(tmp_path / "green.png")
    (tmp_path / "tri.ply").write_text(ply_text([[0, 0, 0], [1, 0, 0], [0, 1, 0]], [[0, 1, 2]]))
    path = tmp_path / "s.toml"
    path.write_text('mesh = "tri.ply"\n[material]\ntexture = "green.png"\n')
    _, found = load_warning(path)
    assert len(found) == 1 and "s.toml" in found[0] and "no texture coordinates" in found[0], found


@pytest.mark.parametrize(
    "size, expected",
    [
        ("[32768, 32768]", "size: expected at most 67,108,864 pixels (8192x8192"),
        ("[40000, 10]", "size[0] (width): expected an integer <= 32768, got 40000"),
    ],
)
def test_a_scene_file_asking_for_a_frame_over_the_limit_is_refused(tmp_path, size, expected):
    (tmp_path / "tri.ply").write_text(ply_text([[0, 0, 0], [1, 0, 0], [0, 1, 0]], [[0, 1, 2]]))
    path = tmp_path / "s.toml"
    path.write_text(f'mesh = "tri.ply"\nsize = {size}\n')
    with pytest.raises(glphong.SceneFileError) as excinfo:
        glphong.load_scene(path)
    one_line_error(excinfo, "s.toml", expected)
    path.write_text('mesh = "tri.ply"\nsize = [8192, 8192]\n')
    assert glphong.load_scene(path).camera.width == 8192  # the limit itself is allowed


# -- glTF (issue 20 items 6, 8, 9; issue 19 items 7, 8) --------------------------------------


def test_a_chain_of_400_nested_nodes_loads_in_one_walk(tmp_path):
    """Was 24 s for 200 nodes and about 9 minutes for 400 (a path search per node); now
    a quarter of a second."""
    path = write_gltf(tmp_path / "chain.gltf", chain_nodes(400))
    code = textwrap.dedent(
        f"""
        from glphong.mesh_files import load_objects
        objects, _ = load_objects({str(path)!r})
        print(len(objects), objects[-1].transform[0, 3])
        """
    )
    try:
        r = run_python(code, timeout=20)
    except subprocess.TimeoutExpired:
        pytest.fail("a chain of 400 nested glTF nodes took over 20 s to load")
    assert r.returncode == 0, r.stderr
    count, x = r.stdout.split()
    assert count == "400" and float(x) == pytest.approx(3.99)  # 399 translations of 0.01


def test_a_node_chain_asks_trimesh_for_no_transform_per_node(tmp_path, monkeypatch):
    """The cause of the 400-node time: trimesh's SceneGraph.get (a path search) once per node;
    017f1e2 made 50 calls for a chain of 50, the one walk makes none."""
    from trimesh.scene.transforms import SceneGraph

    calls = []
    original = SceneGraph.get
    monkeypatch.setattr(SceneGraph, "get", lambda self, *a, **kw: calls.append(a) or original(self, *a, **kw))
    objects, _ = load_objects(write_gltf(tmp_path / "chain.gltf", chain_nodes(50)))
    assert len(objects) == 50
    assert len(calls) < 5, f"{len(calls)} calls of SceneGraph.get for 50 nodes"


def test_objects_come_in_the_files_node_order_with_their_names(tmp_path):
    nodes = [
        {"mesh": 0, "name": "a"},
        {"mesh": 0, "name": "b", "translation": [2, 0, 0], "children": [3]},
        {"mesh": 0, "name": "c", "translation": [4, 0, 0]},
        {"mesh": 0, "name": "d", "translation": [0, 2, 0]},
        {"mesh": 0},
    ]
    path = write_gltf(tmp_path / "order.gltf", nodes, roots=[2, 0, 1, 4])
    objects, _ = load_objects(path)
    assert [o.name for o in objects] == ["a", "b", "c", "d", "4"]  # trimesh's order: b d a c 4
    np.testing.assert_allclose(objects[3].transform[:3, 3], [2, 2, 0])  # d under b
    assert objects[0].mesh is objects[4].mesh


def test_a_gltf_node_cycle_is_a_one_line_error(tmp_path):
    path = write_gltf(tmp_path / "cycle.gltf", [{"mesh": 0, "children": [1]}, {"mesh": 0, "children": [0]}])
    with pytest.raises(glphong.SceneFileError) as excinfo:
        glphong.load_scene(path)
    one_line_error(excinfo, "cycle.gltf", "node 0 is its own ancestor")


def test_a_node_with_two_parents_is_a_one_line_error(tmp_path):
    nodes = [{"children": [2]}, {"children": [2]}, {"mesh": 0}]
    path = write_gltf(tmp_path / "dag.gltf", nodes, roots=[0, 1])
    with pytest.raises(glphong.SceneFileError) as excinfo:
        glphong.load_scene(path)
    one_line_error(excinfo, "dag.gltf", "nodes[2]: placed twice")


@pytest.mark.parametrize(
    "nodes, expected",
    [
        ([{"mesh": 0, "scale": [1e308, 1e308, 1e308]}], "an entry of 1e+308, expected at most 3.4e+38"),
        ([{"scale": [1e308, 1, 1], "children": [1]}, {"mesh": 0, "scale": [1e308, 1, 1]}], "not finite"),
    ],
)
def test_a_node_scale_of_1e308_is_a_one_line_error(tmp_path, nodes, expected):
    path = write_gltf(tmp_path / "huge.gltf", nodes)
    with pytest.raises(glphong.SceneFileError) as excinfo:
        glphong.load_scene(path)
    one_line_error(excinfo, "huge.gltf", expected)


@pytest.mark.parametrize(
    "uri, reason", [("../outside.png", "outside the folder"), ("nosuch.png", "not found")]
)
def test_a_gltf_texture_outside_the_folder_or_missing_is_warned_about(tmp_path, uri, reason):
    Image.new("RGB", (2, 2), (255, 0, 0)).save(tmp_path / "outside.png")
    (tmp_path / "model").mkdir()
    path = write_gltf(tmp_path / "model" / "t.gltf", [{"mesh": 0}], images=[{"uri": uri}])
    scene, found = load_warning(path)
    assert scene.objects[0].material.texture is None
    assert len(found) == 1, found
    assert "t.gltf" in found[0] and repr(uri) in found[0] and reason in found[0], found


def test_gltf_extensions_not_read_are_one_warning(tmp_path):
    material = {
        "pbrMetallicRoughness": {"baseColorFactor": [1, 0, 0, 1]},
        "extensions": {"KHR_materials_emissive_strength": {"emissiveStrength": 5}},
    }
    extra = {"extensionsUsed": ["KHR_materials_emissive_strength", "KHR_materials_clearcoat"]}
    path = write_gltf(tmp_path / "ext.gltf", [{"mesh": 0}], material=material, extra=extra)
    scene, found = load_warning(path)
    assert tuple(scene.objects[0].material.color) == (1.0, 0.0, 0.0)
    assert len(found) == 1, found
    assert "ext.gltf" in found[0] and "KHR_materials_emissive_strength, KHR_materials_clearcoat" in found[0]


def test_broken_json_in_a_glb_is_still_one_line(tmp_path):
    header, blob = triangle_header([{"mesh": 0}])
    data = bytearray(glb_bytes(header, blob))
    data[20] = ord("x")  # the JSON chunk opens with "x" instead of "{"
    path = tmp_path / "broken.glb"
    path.write_bytes(bytes(data))
    with pytest.raises(glphong.GlphongError) as excinfo:
        glphong.load_scene(path)
    one_line_error(excinfo, "broken.glb")


def test_texture_bombs_in_glb_and_obj_files_are_warned_about_not_dropped(tmp_path):
    bomb = png_bytes(30000, 30000, rows=1)
    header, blob = triangle_header([{"mesh": 0}], images=[{"bufferView": 3, "mimeType": "image/png"}])
    header["bufferViews"].append({"buffer": 0, "byteOffset": len(blob), "byteLength": len(bomb)})
    blob += bomb
    header["buffers"][0]["byteLength"] = len(blob)
    glb = tmp_path / "bomb.glb"
    glb.write_bytes(glb_bytes(header, blob))
    scene, found = load_warning(glb)
    assert scene.objects[0].material.texture is None
    assert len(found) == 1 and "bomb.glb" in found[0] and "too large" in found[0], found
    (tmp_path / "bomb.png").write_bytes(bomb)
    (tmp_path / "m.mtl").write_text("newmtl paint\nKd 1 0 0\nmap_Kd bomb.png\n")
    (tmp_path / "m.obj").write_text(obj_text("m.mtl"))
    scene, found = load_warning(tmp_path / "m.obj")
    assert scene.material.texture is None and tuple(scene.material.color) == (1.0, 0.0, 0.0)
    assert len(found) == 1 and "m.obj" in found[0] and "'bomb.png'" in found[0], found


# -- the fuzz test: mutated GLB, OBJ, MTL, PNG, PLY and TOML files -----------------------------


def test_a_scene_file_scale_of_1e308_is_a_one_line_error_naming_the_key(tmp_path):
    """Found by the fuzz test: an OverflowError from the determinant check."""
    (tmp_path / "tri.ply").write_text(ply_text([[0, 0, 0], [1, 0, 0], [0, 1, 0]], [[0, 1, 2]]))
    path = tmp_path / "s.toml"
    path.write_text('[[objects]]\nmesh = "tri.ply"\ntranslate = [1, 0, 0]\nscale = 1e308\n')
    with pytest.raises(glphong.SceneFileError) as excinfo:
        glphong.load_scene(path)
    one_line_error(excinfo, "s.toml", "objects[0].translate, objects[0].scale:", "got one of 1e+308")


def _sweep(tmp_path, per_kind: int, cli_every: int, seed: int = 0):
    code = textwrap.dedent(
        f"""
        import json, sys
        from pathlib import Path
        sys.path.insert(0, {str(ROOT / "tests")!r})
        from support import hostile
        print(json.dumps(hostile.fuzz_sweep(Path({str(tmp_path)!r}), {per_kind}, {cli_every}, {seed})))
        """
    )
    r = run_python(code, timeout=60 + per_kind * 30)
    assert r.returncode == 0, r.stderr
    result = json.loads(r.stdout.splitlines()[-1])
    assert not result["failures"], "\n\n".join(result["failures"][:10])
    # ru_maxrss: the sweep's own peak over every case; a command's includes what it inherited
    assert result["peak_kib"] < 1 << 20, f"the in-process cases peaked at {result['peak_kib'] // 1024} MB"
    assert result["cli_peak_kib"] < 1 << 20, f"a glphong render peaked at {result['cli_peak_kib'] // 1024} MB"
    return result


def test_fuzzed_files_give_a_picture_or_a_one_line_error(tmp_path):
    """252 mutated files (36 of each of GLB, OBJ, MTL, PNG, ASCII and binary PLY, TOML:
    truncated, bytes flipped, JSON values or numbers and names replaced), each loaded and drawn
    24 x 24 on the CPU in one process (a 10 s alarm each); one GLB, OBJ, PLY and TOML case also
    through ``glphong render`` in a fresh process (30 s limit, start-up included). Each is a
    picture or a one-line GlphongError (the command: exit 0 with the picture, or exit 1 with one
    error line after any one-line warnings), never a traceback or a hang; peak RSS under 1 GB
    (the sweep's own peak; a command's ru_maxrss, which includes what it inherited at fork).
    Seeded: the same cases every run."""
    result = _sweep(tmp_path, 36, 36)
    assert result["cli"] == 4 and sum(result["counts"].values()) == 252
    assert result["counts"].get("picture", 0) > 20 and result["counts"].get("error", 0) > 20  # both reached


@pytest.mark.fuzz
@pytest.mark.skipif(
    "GLPHONG_FUZZ_CASES" not in os.environ,
    reason="the long fuzz run: GLPHONG_FUZZ_CASES=500 pytest -m fuzz tests/test_hostile_files.py",
)
def test_many_more_fuzzed_files(tmp_path):
    """As above with GLPHONG_FUZZ_CASES cases of each kind (other seeds than the default run's)
    and every 50th GLB, OBJ, PLY and TOML through the command line."""
    _sweep(tmp_path, int(os.environ["GLPHONG_FUZZ_CASES"]), 50, seed=1)
