"""GPU frames of the course scene's stand-in, 512x512, on one warm Renderer (default backend)."""

from __future__ import annotations

from dataclasses import replace

import glphong

from .common import close_renderer, cone_cameras, require, stand_in


class DefaultFrame:
    """`Renderer.render(scene)`: Phong, 3 point lights, colour read back as float32."""

    def setup(self):
        self.scene = stand_in()
        self.renderer = glphong.Renderer()
        self.renderer.render(self.scene)  # context, program and buffers made before the clock

    def teardown(self):
        close_renderer(self)

    def time_render(self):
        self.renderer.render(self.scene)


class OrbitFrame:
    """A new Scene per frame, `dataclasses.replace(scene, camera=c)`, over 24 cameras circling
    the still camera's view direction 10 degrees off it (what a batch orbit, a turntable and
    the tweak page draw): the still frame's pixels plus whatever a new Scene costs."""

    def setup(self):
        self.scene = stand_in()
        self.cameras = cone_cameras(self.scene.camera)
        self.k = 0
        self.renderer = glphong.Renderer()
        self.renderer.render(self.scene)

    def teardown(self):
        close_renderer(self)

    def time_render(self):
        self.k = (self.k + 1) % len(self.cameras)
        self.renderer.render(replace(self.scene, camera=self.cameras[self.k]))


class AllChannels:
    """The default frame with every output channel (`outputs=glphong.CHANNELS`: colour, alpha,
    depth, normal, id), read back as a `glphong.Frame`."""

    def setup(self):
        require("CHANNELS", "Frame")
        self.scene = stand_in()
        self.outputs = tuple(glphong.CHANNELS)
        self.renderer = glphong.Renderer()
        self.renderer.render(self.scene, outputs=self.outputs)

    def teardown(self):
        close_renderer(self)

    def time_render(self):
        self.renderer.render(self.scene, outputs=self.outputs)
