"""The README's examples, and the getting-started page's, work as written."""

from __future__ import annotations

import re
from pathlib import Path

import glphong

README = Path(__file__).resolve().parent.parent / "README.md"
GETTING_STARTED = README.parent / "docs" / "getting-started.md"


def test_scene_file_example_loads(tmp_path):
    import trimesh

    text = GETTING_STARTED.read_text()
    toml = re.search(r"```toml\n(.*?)```", text, re.S).group(1)
    (tmp_path / "scene.toml").write_text(toml)
    trimesh.creation.icosphere(2, radius=0.1).apply_translation((0, 0.1, 0)).export(tmp_path / "bunny.ply")
    scene = glphong.load_scene(tmp_path / "scene.toml")
    assert (scene.camera.width, scene.camera.height) == (640, 480)
    assert scene.camera.fov_y == 40.0 and len(scene.lights) == 1 and scene.material.shininess == 32.0


def test_readme_starts_with_the_two_commands():
    lines = README.read_text().splitlines()
    block = lines[lines.index("```sh") + 1 : lines.index("```sh") + 3]
    assert "pip install ." in block[0] and "glphong render -o knot.png" in block[0]
    assert block[1].startswith("bash .ci/run")
    assert "python -m pytest -q" in (README.parent / ".ci" / "run").read_text()


def test_readme_links_to_documentation_pages_that_exist():
    links = re.findall(r"\]\((docs/[^)#]+)", README.read_text())
    assert "docs/index.md" in links and "docs/contributing.md" in links
    missing = [link for link in links if not (README.parent / link).is_file()]
    assert not missing, f"README links to missing pages: {missing}"
