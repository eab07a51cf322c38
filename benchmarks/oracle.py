"""The NumPy oracle (glphong.cpu.render_cpu), on the CPU alone."""

from __future__ import annotations

from .common import stand_in


class Oracle:
    """A Phong frame of the course scene's stand-in, 512x512, by `glphong.cpu.render_cpu`."""

    timeout = 120.0

    def setup(self):
        from glphong.cpu import render_cpu

        self.render_cpu = render_cpu
        self.scene = stand_in()
        render_cpu(self.scene, "phong")  # normals and other per-mesh caches made once

    def time_render_cpu(self):
        self.render_cpu(self.scene, "phong")
