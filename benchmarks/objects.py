"""Scenes of many objects (bench/scenes.objects_and_their_union), 512x512, still and orbiting."""

from __future__ import annotations

from dataclasses import replace

import glphong

from .common import close_renderer, cone_cameras, require, scenes


class Objects:
    """'100 objects': 100 meshes of 1,000 triangles each; '10,000 instances': one 100-triangle
    mesh placed 10,000 times (one upload, instanced). time_still draws the same Scene again,
    time_orbit a new Scene per frame over 24 cameras 10 degrees off the still one."""

    params = ["100 objects", "10,000 instances"]
    param_names = ["scene"]
    timeout = 180.0

    def setup(self, which):
        require("Object", "DirectionalLight", "transforms")
        if which == "100 objects":
            self.scene, _ = scenes().objects_and_their_union(100, 1000, distinct_meshes=True)
        else:
            self.scene, _ = scenes().objects_and_their_union(10_000, 100, distinct_meshes=False)
        self.cameras = cone_cameras(self.scene.camera)
        self.k = 0
        self.renderer = glphong.Renderer()
        self.renderer.render(self.scene)

    def teardown(self, which):
        close_renderer(self)

    def time_still(self, which):
        self.renderer.render(self.scene)

    def time_orbit(self, which):
        self.k = (self.k + 1) % len(self.cameras)
        self.renderer.render(replace(self.scene, camera=self.cameras[self.k]))
