"""GLSL loading: #include resolution, defines, and errors that name the file and line."""

from __future__ import annotations

from pathlib import Path

import pytest

import glphong
from glphong.gpu.programs import builtin_shader_dir, find_program, preprocess

from support.analytic import sphere_scene


def test_builtin_programs_are_found_and_include_the_lighting_once():
    folder = builtin_shader_dir()
    for mode in ("phong", "gouraud", "flat"):
        stages = find_program(mode, [folder])
        assert "vertex_shader" in stages and "fragment_shader" in stages
    src = preprocess(folder / "phong.frag", [folder], {"NUM_LIGHTS": 3})
    assert src.text.count("vec3 phong_lighting(") == 1
    assert src.text.splitlines()[1] == "#define NUM_LIGHTS 3"
    assert [Path(f).name for f in src.files] == ["phong.frag", "lighting.glsl"]


def _write(folder: Path, name: str, text: str) -> Path:
    path = folder / name
    path.write_text(text)
    return path


PASS_VERT = """#version 330 core
in vec3 in_position;
uniform mat4 u_mvp;
void main() { gl_Position = u_mvp * vec4(in_position, 1.0); }
"""


def test_compile_error_names_the_included_file_and_line(tmp_path, gpu_renderer):
    _write(tmp_path, "broken.vert", PASS_VERT)
    _write(tmp_path, "extra.glsl", "// helper\nvec3 tint() {\n  return vec3(1.0) +;\n}\n")
    _write(
        tmp_path,
        "broken.frag",
        '#version 330 core\n#include "extra.glsl"\nout vec4 f;\nvoid main() { f = vec4(tint(), 1.0); }\n',
    )
    with (
        glphong.Renderer(gpu_renderer.backend, shader_dir=tmp_path) as r,
        pytest.raises(glphong.ShaderError) as info,
    ):
        r.render(sphere_scene(1, width=16, height=16), "broken")
    err = info.value
    assert Path(err.file).name == "extra.glsl" and err.line == 3, str(err)
    assert str(err).startswith(f"{err.file}:3: ")


def test_compile_error_in_the_main_file_after_an_include(tmp_path, gpu_renderer):
    _write(tmp_path, "bad.vert", PASS_VERT)
    _write(
        tmp_path,
        "bad.frag",
        '#version 330 core\n#include "lighting.glsl"\nout vec4 f;\n'
        "void main() {\n  f = vec4(undefined_thing, 1.0);\n}\n",
    )
    with (
        glphong.Renderer(gpu_renderer.backend, shader_dir=tmp_path) as r,
        pytest.raises(glphong.ShaderError) as info,
    ):
        r.render(sphere_scene(1, width=16, height=16), "bad")
    assert Path(info.value.file).name == "bad.frag" and info.value.line == 5, str(info.value)


def test_link_error_is_a_shader_error(tmp_path, gpu_renderer):
    _write(tmp_path, "nolink.vert", PASS_VERT)
    # Declared, never defined: compiles, fails to link.
    _write(
        tmp_path,
        "nolink.frag",
        "#version 330 core\nvec3 never_defined();\nout vec4 f;\n"
        "void main() { f = vec4(never_defined(), 1.0); }\n",
    )
    with (
        glphong.Renderer(gpu_renderer.backend, shader_dir=tmp_path) as r,
        pytest.raises(glphong.ShaderError, match="nolink"),
    ):
        r.render(sphere_scene(1, width=16, height=16), "nolink")


def test_missing_and_cyclic_includes(tmp_path):
    _write(tmp_path, "a.frag", '#version 330 core\n#include "nowhere.glsl"\n')
    with pytest.raises(glphong.ShaderError, match=r"a\.frag:2: #include \"nowhere.glsl\" not found"):
        preprocess(tmp_path / "a.frag", [tmp_path], {})
    _write(tmp_path, "b.glsl", '#include "c.glsl"\n')
    _write(tmp_path, "c.glsl", '#include "b.glsl"\n')
    with pytest.raises(glphong.ShaderError, match="includes itself"):
        preprocess(tmp_path / "b.glsl", [tmp_path], {})


def test_unknown_shading_mode_is_refused(gpu_renderer):
    with pytest.raises(ValueError, match="shading: expected one of 'flat', 'gouraud', 'phong'"):
        gpu_renderer.render(sphere_scene(1, width=16, height=16), "toon")


def test_a_renderer_keeps_working_after_a_shader_error(tmp_path, gpu_renderer):
    _write(tmp_path, "oops.vert", PASS_VERT)
    _write(tmp_path, "oops.frag", "#version 330 core\nout vec4 f;\nvoid main() { f = 1; }\n")
    with glphong.Renderer(gpu_renderer.backend, shader_dir=tmp_path) as r, pytest.raises(glphong.ShaderError):
        r.render(sphere_scene(1, width=16, height=16), "oops")
        image = r.render(sphere_scene(1, width=16, height=16), "phong")
        assert image[8, 8].sum() > 0


def test_a_program_without_in_position_is_a_clear_error(tmp_path, gpu_renderer):
    _write(tmp_path, "nopos.vert", "#version 330 core\nvoid main() { gl_Position = vec4(0.0); }\n")
    _write(tmp_path, "nopos.frag", "#version 330 core\nout vec4 f;\nvoid main() { f = vec4(1.0); }\n")
    with (
        glphong.Renderer(gpu_renderer.backend, shader_dir=tmp_path) as r,
        pytest.raises(glphong.ShaderError, match="in_position"),
    ):
        r.render(sphere_scene(1, width=16, height=16), "nopos")


OUTSIDE = [
    '"/etc/passwd"',
    '"../../etc/hostname"',
    "</etc/os-release>",
    '"/proc/self/environ"',
    '"../outside.glsl"',
    '"link_out.glsl"',
    '"sub/../../outside.glsl"',
    '"/nonexistent/x.glsl"',
]


@pytest.mark.parametrize("name", OUTSIDE)
def test_an_include_outside_the_shader_folders_is_refused_and_reveals_nothing(tmp_path, name):
    folder = tmp_path / "shaders"
    (folder / "sub").mkdir(parents=True)
    _write(tmp_path, "outside.glsl", "const float SECRET = 42.0;\n")
    (folder / "link_out.glsl").symlink_to(tmp_path / "outside.glsl")
    _write(folder, "a.frag", f"#version 330 core\n#include {name}\nvoid main() {{}}\n")
    with pytest.raises(glphong.ShaderError) as info:
        preprocess(folder / "a.frag", [folder, builtin_shader_dir()], {})
    written = name[1:-1]
    message = str(info.value)
    assert (
        message == f'{(folder / "a.frag").resolve()}:2: #include "{written}" not found: an include '
        f"names a file inside the shader folders"
    )
    assert info.value.line == 2 and "SECRET" not in message and str(tmp_path / "outside") not in message


def test_an_include_inside_the_folders_may_go_through_a_symlink_that_stays_inside(tmp_path):
    folder = tmp_path / "shaders"
    (folder / "lib").mkdir(parents=True)
    _write(folder, "lib/real.glsl", "float real_one() { return 1.0; }\n")
    (folder / "alias.glsl").symlink_to(folder / "lib" / "real.glsl")
    _write(folder, "a.frag", '#version 330 core\n#include "alias.glsl"\n#include "lib/../lib/real.glsl"\n')
    src = preprocess(folder / "a.frag", [folder], {})
    assert src.text.count("real_one") == 2


def test_the_size_limit_counts_every_included_byte(tmp_path):
    from glphong.gpu.programs import MAX_PROGRAM_BYTES

    _write(tmp_path, "big.glsl", "// " + "x" * (MAX_PROGRAM_BYTES // 8) + "\n")
    # Each file is small; included ten times over (no include guard), they pass the limit.
    _write(tmp_path, "a.frag", "#version 330 core\n" + '#include "big.glsl"\n' * 10)
    with pytest.raises(
        glphong.ShaderError,
        match=f"over the limit of {MAX_PROGRAM_BYTES} bytes "
        r"\(counting every included file\)",
    ):
        preprocess(tmp_path / "a.frag", [tmp_path], {})
    _write(tmp_path, "b.frag", "#version 330 core\n" + '#include "big.glsl"\n' * 7)
    assert len(preprocess(tmp_path / "b.frag", [tmp_path], {}).files) == 8


def test_a_geometry_stage_marked_only_where_a_define_is_left_out_without_it(tmp_path):
    """The built-in flat mode's geometry stage is used only where NORMAL_MAPPED (it bends the
    face normal by the map at the face's centre); its other programs find the face normal in
    the fragment stage. A geometry stage without the marker is always a stage."""
    from glphong.gpu.programs import drop_optional_geometry

    stages = find_program("flat", [builtin_shader_dir()])
    assert "geometry_shader" in stages
    plain: dict = {"NUM_LIGHTS": 1}
    assert "geometry_shader" not in drop_optional_geometry(stages, plain)
    assert plain["NO_GEOMETRY_STAGE"] == 1
    mapped: dict = {"NUM_LIGHTS": 1, "NORMAL_MAPPED": 1}
    assert drop_optional_geometry(stages, mapped) == stages and "NO_GEOMETRY_STAGE" not in mapped
    for name, text in (
        ("mine.vert", "#version 330 core\nvoid main() {}\n"),
        ("mine.frag", "#version 330 core\nvoid main() {}\n"),
    ):
        (tmp_path / name).write_text(text)
    (tmp_path / "mine.geom").write_text("#version 330 core\n// a stage of my own\nvoid main() {}\n")
    own = find_program("mine", [tmp_path])
    assert drop_optional_geometry(own, {}) == own
