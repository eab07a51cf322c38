"""Where a GPU frame is drawn and how it comes back: the framebuffer of a size (colour, depth and
the packed channels, multisampled or not, with its resolve), the read-back into reused arrays,
and the channels decoded from it (docs/conventions.md section 11)."""

from __future__ import annotations

import sys
from collections.abc import Sequence
from typing import Any

import numpy as np

#: Framebuffers kept at once, one per image size.
TARGET_CACHE_SIZE = 4


#: The channels beyond colour: one RGBA32UI colour attachment (1) holds them all, packed by
#: shaders/lighting.glsl's write_channels (1 / depth, id + 1, normal in 16-bit fractions).
EXTRA_CHANNELS = ("depth", "normal", "object_id")


_RESOLVE_VERT = """#version 330 core
void main() {  // one triangle over the whole viewport
    vec2 p = vec2((gl_VertexID << 1) & 2, gl_VertexID & 2);
    gl_Position = vec4(p * 2.0 - 1.0, 0.0, 1.0);
}
"""


_RESOLVE_FRAG = """#version 330 core
uniform usampler2DMS u_channels;
layout(location = 0) out uvec4 o_channels;
void main() {  // one sample, never an average (an average of two ids is no id)
    o_channels = texelFetch(u_channels, ivec2(gl_FragCoord.xy), 0);
}
"""


def channel_words(names: Sequence[str], objects: int = 2) -> int:
    """How many words of the channels attachment a frame asking for `names` of a scene of
    `objects` objects reads: 1 for depth alone, 2 with the id, 4 with the normal (words 2 and
    3). The id of a scene of one object is 0 wherever anything was drawn, which word 0 says
    (1 / depth is never 0 there): there, depth and id read 1 word."""
    if "normal" in names:
        return 4
    return 2 if "object_id" in names and objects > 1 else 1


class Recycler:
    """Whole-frame output arrays handed out again once nobody holds them.

    A frame of every channel returns about 10 MB of new arrays at 512 x 512; glibc gives
    blocks that size back to the system when they are freed and faults them in again page by
    page in the next frame, which costs more than filling them. The recycler keeps the last
    few arrays of each shape and dtype (`PER_SHAPE`: a batch holds several frames at once
    while they are written) and hands one out again only when its own reference is the only
    one left (the caller dropped the frame, and every view of it: a view holds its base), so
    an array a caller still holds is never written."""

    #: Shapes and dtypes kept at once (least recently used dropped): a frame of every channel
    #: uses four, so two image sizes in turn are still served.
    KEEP = 8
    #: Arrays kept of one shape and dtype: a batch's frames waiting for its writing threads
    #: (twice the threads, `engine.FrameWriter`) and the one being drawn.
    PER_SHAPE = 6

    def __init__(self) -> None:
        self._kept: dict[tuple, list[np.ndarray]] = {}

    def empty(self, shape: tuple, dtype) -> np.ndarray:
        key = (tuple(shape), np.dtype(dtype).str)
        kept = self._kept.pop(key, [])
        for k in range(len(kept)):
            # References: the list's and getrefcount's argument: nobody else's.
            if sys.getrefcount(kept[k]) == 2:
                arr = kept.pop(k)
                break
        else:
            arr = np.empty(shape, dtype)
            if len(kept) >= self.PER_SHAPE:
                kept.pop(0)  # the one handed out longest ago
        kept.append(arr)
        self._kept[key] = kept  # most recently used last
        while len(self._kept) > self.KEEP:
            self._kept.pop(next(iter(self._kept)))
        return arr


def decode_channels(
    packed: np.ndarray,
    names: Sequence[str],
    scratch: np.ndarray | None = None,
    arrays: Recycler | None = None,
) -> dict[str, np.ndarray]:
    """depth (H, W) float32 (inf where nothing), normal (H, W, 3) float32 (0 there) and
    object_id (H, W) int32 (-1 there), those of them in `names`, from the (H, W, k) uint32
    channels attachment (its first k = `channel_words(names, objects)` words, packed as
    shaders/lighting.glsl's write_channels says; with k = 1 the id is 0 where word 0 is not).
    Every array returned is new (the normal a view of the first three of four components):
    `packed` may be reused after. `scratch`: an
    (H, W, 4) int16 array to use for the normal's halves (reused frame after frame, it saves
    the page faults of a new one). `arrays`: where the returned arrays come from (a
    `Recycler`; new ones without)."""
    out: dict[str, np.ndarray] = {}
    new = arrays.empty if arrays is not None else np.empty
    hw = packed.shape[:2]
    if "depth" in names:
        inv = packed[..., 0].view(np.float32)
        with np.errstate(divide="ignore"):
            out["depth"] = np.divide(np.float32(1), inv, out=new(hw, np.float32))
    if "object_id" in names and packed.shape[2] == 1:  # one object: 0 where drawn (`channel_words`)
        drawn = np.not_equal(packed[..., 0], 0)
        out["object_id"] = np.subtract(drawn, np.int32(1), out=new(hw, np.int32), dtype=np.int32)
    elif "object_id" in names:
        out["object_id"] = np.subtract(packed[..., 1].view(np.int32), np.int32(1), out=new(hw, np.int32))
    if "normal" in names:
        # Words 2 and 3 are x, y, z, 0 as little-endian int16 halves: copied together (one
        # 8-byte move a pixel), one contiguous multiply to float32, and the normal is a view of
        # the first three of the four (a copy of 3 of 4 would cost twice the rest).
        shape = packed.shape[:2] + (4,)
        q = scratch if scratch is not None and scratch.shape == shape else np.empty(shape, np.int16)
        q.view(np.uint64)[..., 0] = packed.view(np.uint64)[..., 1]
        out["normal"] = np.multiply(q, np.float32(1 / 32767), out=new(shape, np.float32))[..., :3]
    return out


class _Target:
    """Where a frame is drawn (RGBA8 + 24-bit depth, multisampled when samples > 1) and the
    single-sampled framebuffer it is read back from (the same one without multisampling).

    With `channels` (1, 2 or 4: `channel_words`), colour attachment 1 holds the first that many
    words of depth, object id and normal (R32UI, RG32UI or RGBA32UI), packed by the same
    fragment program (see shaders/lighting.glsl), which writes all four: GL drops the words the
    attachment has not, so a frame of depth and ids clears, stores and reads back half of what
    one with normals does. Multisampled, colour and alpha resolve by averaging the samples;
    depth, normal and id take sample 0: the standard 4x pattern (llvmpipe's, as Direct3D's) has
    no sample at the pixel centre and all four at the same distance from it, so sample 0 is as
    near the centre as any."""

    def __init__(self, ctx, width: int, height: int, samples: int, channels: int = 0):
        size = (width, height)
        self.ctx = ctx
        self.channels = channels
        n = samples if samples > 1 else 0  # GL: 0 is a plain buffer, 1 a one-sample multisampled one
        extra_draw = []
        extra_read = []
        if channels:
            if n:
                extra_draw.append(ctx.texture(size, channels, samples=n, dtype="u4"))
                extra_read.append(ctx.renderbuffer(size, channels, dtype="u4"))
            else:
                extra_draw.append(ctx.renderbuffer(size, channels, dtype="u4"))
        self.draw = ctx.framebuffer(
            color_attachments=[ctx.renderbuffer(size, 4, samples=n), *extra_draw],
            depth_attachment=ctx.depth_renderbuffer(size, samples=n),
        )
        # The blit that averages the colour samples wants as many attachments on both sides;
        # the extra ones are then overwritten with sample 0 by the resolve pass.
        self.read = (
            self.draw
            if samples == 1
            else ctx.framebuffer(color_attachments=[ctx.renderbuffer(size, 4), *extra_read])
        )
        self.extra_read = None
        self._channel_buffer = bytearray()
        self.scratch: np.ndarray | None = None  # the normal's halves, made on the first normal frame
        self._resolve_prog: Any = None
        self._resolve_vao: Any = None
        if extra_read:
            self.extra_read = ctx.framebuffer(color_attachments=extra_read)
            self._resolve_prog = ctx.program(vertex_shader=_RESOLVE_VERT, fragment_shader=_RESOLVE_FRAG)
            self._resolve_prog["u_channels"].value = 0
            self._resolve_vao = ctx.vertex_array(self._resolve_prog, [])

    def clear(self, background, alpha: float) -> None:
        """Colour to the background (alpha: its alpha), depth to 1, and the channels to 0
        (id 0: nothing drawn): one clear per attachment, each masked to it (moderngl clears
        every attachment with one value, as floats; 0.0 is 0 in an integer one too)."""
        fbo = self.draw
        if self.channels:
            off, on = (False,) * 4, (True,) * 4
            fbo.color_mask = [off, on]
            fbo.depth_mask = False  # the depth buffer is cleared once, below
            fbo.clear(0.0, 0.0, 0.0, 0.0)
            fbo.depth_mask = True
            fbo.color_mask = [on, off]
        fbo.clear(float(background[0]), float(background[1]), float(background[2]), float(alpha), depth=1.0)
        if self.channels:
            fbo.color_mask = [(True,) * 4] * 2

    def resolve(self) -> None:
        if self.read is not self.draw:
            self.ctx.copy_framebuffer(self.read, self.draw)  # averages the samples
        if self.extra_read is not None:
            for unit, tex in enumerate(self.draw.color_attachments[1:]):
                tex.use(location=unit)
            self.extra_read.use()
            self.ctx.disable(self.ctx.DEPTH_TEST)
            self._resolve_vao.render(vertices=3)

    def read_channels(self, words: int = 4) -> np.ndarray:
        """(height, width, words) uint32: the first `words` (1, 2 or 4, at most the target's
        `channels`) words of the packed channels attachment, row 0 at the top; a view of a
        buffer the next read overwrites."""
        fbo = self.extra_read if self.extra_read is not None else self.draw
        w, h = fbo.size
        if len(self._channel_buffer) != w * h * 4 * words:
            self._channel_buffer = bytearray(w * h * 4 * words)
        fbo.read_into(
            self._channel_buffer,
            attachment=0 if self.extra_read is not None else 1,
            components=words,
            dtype="u4",
            alignment=1,
        )
        return np.frombuffer(self._channel_buffer, np.uint32).reshape(h, w, words)

    def release(self) -> None:
        fbos = {id(f): f for f in (self.draw, self.read, self.extra_read) if f is not None}
        attachments = {
            id(a): a
            for fbo in fbos.values()
            for a in (*fbo.color_attachments, fbo.depth_attachment)
            if a is not None
        }
        for attachment in attachments.values():
            attachment.release()
        for fbo in fbos.values():
            fbo.release()
        for obj in (self._resolve_vao, self._resolve_prog):
            if obj is not None:
                obj.release()


def _channels(
    names: Sequence[str], pixels: np.ndarray | None, extra: dict[str, np.ndarray]
) -> dict[str, np.ndarray]:
    """The asked channels from what was read back: pixels (H, W, 3 or 4) as the frame's dtype
    (float32 k / 255 as the driver reads it, or uint8; None where no colour or alpha was
    asked for), a `Recycler`'s; extra: the decoded depth, normal and object_id
    (`decode_channels`). Where RGBA was read (alpha asked for), colour is a view of the
    first three components, and alpha of the fourth where float32: copying 3 of 4
    components out costs more than the rest."""
    out: dict[str, np.ndarray] = {}
    # The attachments were cleared to the values of uncovered pixels.
    if pixels is not None:
        if "color" in names:
            out["color"] = pixels[..., :3] if pixels.shape[2] == 4 else pixels
        if "alpha" in names:
            alpha = pixels[..., 3]
            if alpha.dtype != np.float32:
                alpha = np.multiply(alpha, np.float32(1 / 255), dtype=np.float32)
            out["alpha"] = alpha
    out.update((name, extra[name]) for name in names if name in extra)
    return {name: out[name] for name in names}
