"""A batch of PNGs on disk through glphong's batch API."""

from __future__ import annotations

import inspect
import shutil
import tempfile
from pathlib import Path

import glphong

from .common import close_renderer, cone_cameras, require, stand_in


class BatchPNGs:
    """`glphong.batch.render_views`: 8 views of the course scene's stand-in, 512x512, into a
    temporary folder (images/00000.png ... and transforms.json), on a warm Renderer."""

    timeout = 120.0

    def setup(self):
        require("glphong.batch")
        from glphong import batch

        if (
            not hasattr(batch, "render_views")
            or "renderer" not in inspect.signature(batch.render_views).parameters
        ):
            raise NotImplementedError("this glphong.batch has no render_views(..., renderer=)")
        self.render_views = batch.render_views
        self.scene = stand_in()
        self.cameras = cone_cameras(self.scene.camera, count=8)
        self.folder = Path(tempfile.mkdtemp(prefix="glphong-asv-"))
        self.renderer = glphong.Renderer()
        self.render_views(self.scene, self.cameras[:1], self.folder / "warm", renderer=self.renderer)

    def teardown(self):
        close_renderer(self)
        if hasattr(self, "folder"):
            shutil.rmtree(self.folder, ignore_errors=True)

    def time_render_views(self):
        self.render_views(self.scene, self.cameras, self.folder / "views", renderer=self.renderer)
