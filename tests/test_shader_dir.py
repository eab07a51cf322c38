"""glphong.Renderer(shader_dir=DIR): programs of your own from Python, with the built-in
include resolution and errors that name your file and line (issue 5)."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest

import glphong
from glphong.gpu.programs import builtin_shader_dir

from support.analytic import sphere_scene

VERT = """#version 330 core
in vec3 in_position;
uniform mat4 u_mvp;
void main() { gl_Position = u_mvp * vec4(in_position, 1.0); }
"""


def write(folder: Path, name: str, text: str) -> Path:
    path = folder / name
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text)
    return path


def covered(image, background=(0, 0, 0)):
    return np.any(np.abs(image - np.asarray(background)) > 0.5 / 255, axis=2)


@pytest.fixture
def scene():
    return sphere_scene(2, width=64, height=64)


@pytest.fixture
def backend(gpu_renderer):
    return gpu_renderer.backend


def test_a_mode_of_your_own_is_listed_and_drawn_with_its_uniforms(tmp_path, backend, scene):
    write(tmp_path, "unlit.vert", VERT)
    write(
        tmp_path,
        "unlit.frag",
        "#version 330 core\nuniform vec3 u_colour;\nuniform float u_gain;\n"
        "out vec4 f;\nvoid main() { f = vec4(u_colour * u_gain, 1.0); }\n",
    )
    with glphong.Renderer(backend, shader_dir=tmp_path) as r:
        assert "unlit" in r.shadings and "phong" in r.shadings
        uniforms = r.program_uniforms("unlit")
        assert uniforms["u_colour"] == {"type": "vec3", "array_length": 1}
        assert uniforms["u_gain"]["type"] == "float"
        image = r.render(
            scene, "unlit", uniforms={"u_colour": (1.0, 0.5, 0.0), "u_gain": 0.8, "u_not_there": 3.0}
        )
    hit = covered(image)
    assert 0.3 < hit.mean() < 0.9
    assert np.allclose(image[hit], [0.8, 0.4, 0.0], atol=1 / 255)


def test_your_program_replaces_a_builtin_mode_of_the_same_name(tmp_path, backend, scene):
    builtin = builtin_shader_dir()
    shutil.copy(builtin / "phong.vert", tmp_path)
    frag = (builtin / "phong.frag").read_text()
    halved = frag.replace("f_color = vec4(phong_lighting(", "f_color = vec4(0.5 * phong_lighting(")
    assert halved != frag
    write(tmp_path, "phong.frag", halved)  # its #include "lighting.glsl" comes from the built-ins
    with glphong.Renderer(backend) as plain, glphong.Renderer(backend, shader_dir=tmp_path) as mine:
        reference = plain.render(scene, "phong")
        image = mine.render(scene, "phong")
        gouraud_mine = mine.render(scene, "gouraud")
        gouraud_plain = plain.render(scene, "gouraud")
    hit = covered(reference)
    assert np.abs(image[hit] - reference[hit] / 2).max() <= 1.5 / 255
    assert np.array_equal(gouraud_mine, gouraud_plain)  # other modes stay the built-in ones


def test_includes_resolve_in_the_shader_folders_and_next_to_the_file(tmp_path, backend, scene):
    write(
        tmp_path, "lib/tint.glsl", '#include "scale.glsl"\nvec3 tint() { return vec3(0.0, scale(), 0.0); }\n'
    )
    write(tmp_path, "lib/scale.glsl", "float scale() { return 0.6; }\n")  # next to tint.glsl
    write(tmp_path, "green.vert", VERT)
    write(
        tmp_path,
        "green.frag",
        '#version 330 core\n#include "lib/tint.glsl"\n'
        '#include "lighting.glsl"\n'  # found in the built-in folder
        "out vec4 f;\nvoid main() { f = vec4(tint() + 0.0 * u_ka, 1.0); }\n",
    )
    with glphong.Renderer(backend, shader_dir=tmp_path) as r:
        image = r.render(scene, "green")
    hit = covered(image)
    assert hit.any() and np.allclose(image[hit], [0.0, 0.6, 0.0], atol=1 / 255)


def test_a_lighting_glsl_in_the_shader_folder_replaces_the_builtin_include(tmp_path, backend, scene):
    lighting = (builtin_shader_dir() / "lighting.glsl").read_text()
    start = lighting.index("vec3 phong_lighting(")
    write(
        tmp_path,
        "lighting.glsl",
        lighting[:start] + "vec3 phong_lighting(vec3 p, vec3 n, vec3 c) "
        "{ return vec3(0.0, 1.0, 0.0) + 0.0 * u_ka; }\n",
    )
    with glphong.Renderer(backend, shader_dir=tmp_path) as r:
        image = r.render(scene, "phong")
    hit = covered(image)
    assert np.allclose(image[hit], [0.0, 1.0, 0.0], atol=1 / 255)


def test_a_compile_error_names_your_file_and_line(tmp_path, backend, scene):
    write(tmp_path, "bad.vert", VERT)
    path = write(
        tmp_path,
        "bad.frag",
        "#version 330 core\nout vec4 f;\n\nvoid main() {\n"
        "    f = vec4(1.0);\n    f.rgb = nonsense * 2.0;\n}\n",
    )
    with glphong.Renderer(backend, shader_dir=tmp_path) as r, pytest.raises(glphong.ShaderError) as info:
        r.render(scene, "bad")
    err = info.value
    assert Path(err.file) == path.resolve() and err.line == 6
    assert str(err).startswith(f"{err.file}:6: ") and "nonsense" in str(err)
    assert "nonsense" in err.log  # the driver's own log is kept


@pytest.mark.parametrize("bad", ["x * ;", "x * nothing;"], ids=["syntax", "undeclared"])
def test_an_error_in_an_included_file_names_that_file_and_line(tmp_path, backend, scene, bad):
    inc = write(tmp_path, "helpers.glsl", f"// helpers\nfloat half_of(float x) {{\n    return {bad}\n}}\n")
    write(tmp_path, "inc.vert", VERT)
    write(
        tmp_path,
        "inc.frag",
        '#version 330 core\n#include "helpers.glsl"\nout vec4 f;\nvoid main() { f = vec4(half_of(1.0)); }\n',
    )
    with glphong.Renderer(backend, shader_dir=tmp_path) as r, pytest.raises(glphong.ShaderError) as info:
        r.render(scene, "inc")
    assert (Path(info.value.file), info.value.line) == (inc.resolve(), 3), str(info.value)


def test_reload_shaders_picks_up_an_edit_on_disk(tmp_path, backend, scene):
    write(tmp_path, "solid.vert", VERT)
    frag = "#version 330 core\nout vec4 f;\nvoid main() { f = vec4(%s, 1.0); }\n"
    path = write(tmp_path, "solid.frag", frag % "1.0, 0.0, 0.0")
    with glphong.Renderer(backend, shader_dir=tmp_path) as r:
        red = r.render(scene, "solid")
        path.write_text(frag % "0.0, 0.0, 1.0")
        cached = r.render(scene, "solid")  # compiled programs are kept until asked
        r.reload_shaders()
        blue = r.render(scene, "solid")
        path.write_text(frag % "oops")
        r.reload_shaders()
        with pytest.raises(glphong.ShaderError, match=r"solid\.frag:3: "):
            r.render(scene, "solid")
        path.write_text(frag % "0.0, 1.0, 0.0")
        r.reload_shaders()
        green = r.render(scene, "solid")  # a bad edit does not spoil the renderer
    hit = covered(red)
    assert np.allclose(red[hit], [1, 0, 0]) and np.array_equal(cached, red)
    assert np.allclose(blue[hit], [0, 0, 1]) and np.allclose(green[hit], [0, 1, 0])


def test_a_missing_folder_or_stage_is_a_clear_error(tmp_path, backend, scene):
    with pytest.raises(glphong.InvalidValueError, match="shader_dir: expected an existing folder"):
        glphong.Renderer(backend, shader_dir=tmp_path / "nowhere")
    write(tmp_path, "half.vert", VERT)
    with glphong.Renderer(backend, shader_dir=tmp_path) as r:
        assert "half" not in r.shadings  # a mode needs both stages
        with pytest.raises(glphong.InvalidValueError, match="shading: expected one of"):
            r.render(scene, "half")
