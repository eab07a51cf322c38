"""What the GPU renderer keeps uploaded: mesh buffers, textures, and the bounded caches that
hold them, keyed by the identity of the Mesh or Texture they were made from.

A cache holds only a weak reference to the object an entry was made from: when that object
dies, a callback notes its key, and the entry is released at the end of the next frame
(no walk over the entries per frame). Byte totals are kept as running sums.
"""

from __future__ import annotations

import functools
import weakref
from collections.abc import Callable
from typing import Any

import numpy as np

from ..errors import InvalidValueError, ShaderError
from ..plan import mesh_centre
from ..scene import Mesh, Texture

#: Meshes up to this many triangles are drawn front to back (see `MeshBuffers.sort_front_to_back`).
SORT_LIMIT = 60_000
#: The front-to-back order is kept while the eye stays within this share of its distance to the
#: mesh's centre (about 6 degrees of an orbit): a camera moving in small steps re-sorts every
#: few frames, not every frame.
SORT_TOLERANCE = 0.1


def nearest_first(distance: np.ndarray) -> np.ndarray:
    """The indices of `distance` (float) nearest first, to 1/65535 of their range: a stable
    sort of 16-bit keys (NumPy sorts them by radix, a ninth of a float sort's time for 10k
    triangles). Stable: of coincident triangles the first in the mesh is drawn first, and
    kept by GL's LESS, as the oracle keeps it."""
    lo = distance.min() if len(distance) else 0.0
    span = float(distance.max() - lo) if len(distance) else 0.0
    scale = 65535 / span if span > 0 else 0.0
    keys = ((distance - lo) * scale).astype(np.uint16)
    return np.argsort(keys, kind="stable")


def farthest_first(distance: np.ndarray) -> np.ndarray:
    """The indices of `distance` farthest first, equal distances in their order (the oracle
    sorts blended triangles by the same rule, in float64)."""
    return np.argsort(-np.asarray(distance, np.float64), kind="stable")


def _note_death(dead: list, key: int, _ref) -> None:
    dead.append(key)


class ResourceCache:
    """At most `max_count` entries and `max_bytes` bytes (least recently used released first,
    never one the current frame uses), each made by `make(source)` for a source object and
    dropped when that object dies. An entry has `nbytes`, `release()` and gets `source_ref`,
    and `grew`, to call with the bytes of a buffer it adds later (they count as its own)."""

    def __init__(self, make: Callable[[Any], Any], max_count: int, max_bytes: int) -> None:
        self.make = make
        self.max_count, self.max_bytes = max_count, max_bytes
        self.entries: dict[int, Any] = {}
        self.nbytes = 0
        self._dead: list[int] = []

    def __len__(self) -> int:
        return len(self.entries)

    def __getitem__(self, key: int) -> Any:
        return self.entries[key]

    def __contains__(self, key: int) -> bool:
        return key in self.entries

    def values(self):
        return self.entries.values()

    def get(self, source, in_use: set) -> Any:
        key = id(source)
        entry = self.entries.pop(key, None)
        if entry is not None and entry.source_ref() is not source:  # id reused by a new object
            self._drop(entry)
            entry = None
        if entry is None:
            entry = self.make(source)
            entry.source_ref = weakref.ref(source, functools.partial(_note_death, self._dead, key))
            entry.grew = self._grew
            self.nbytes += entry.nbytes
        self.entries[key] = entry  # most recently used last
        in_use.add(id(entry))
        return entry

    def _grew(self, nbytes: int) -> None:
        self.nbytes += nbytes

    def _drop(self, entry) -> None:
        self.nbytes -= entry.nbytes
        entry.release()

    def trim(self, in_use: set) -> None:
        """Release the entries whose object died, then what is over the bounds."""
        while self._dead:
            key = self._dead.pop()
            entry = self.entries.get(key)
            if entry is not None and entry.source_ref() is None:
                self._drop(self.entries.pop(key))
        if len(self.entries) <= self.max_count and self.nbytes <= self.max_bytes:
            return
        for key in list(self.entries):
            if len(self.entries) <= self.max_count and self.nbytes <= self.max_bytes:
                break
            if id(self.entries[key]) not in in_use:
                self._drop(self.entries.pop(key))

    def release_all(self) -> None:
        for entry in self.entries.values():
            entry.release()
        self.entries.clear()
        self.nbytes = 0


class MeshBuffers:
    """A mesh's vertex and index buffers (positions relative to `mesh_centre`, float32), and
    one vertex array per program using them, with the instance slice it was last bound to."""

    source_ref: Any
    grew: Callable[[int], None] | None = None

    def __init__(self, ctx, mesh: Mesh):
        self.ctx = ctx
        self.centre = mesh_centre(mesh)
        self.local = (mesh.vertices - self.centre).astype("f4")  # float64 subtraction first
        self.position = ctx.buffer(self.local)
        self.normal = ctx.buffer(mesh.normals.astype("f4"))
        self.color = None if mesh.colors is None else ctx.buffer(mesh.colors.astype("f4"))
        self.uv = None if mesh.uv is None else ctx.buffer(mesh.uv.astype("f4"))
        self.tangent: Any = None
        self.faces = mesh.faces.astype("u4")
        self.index = ctx.buffer(self.faces)
        self.nbytes = sum(
            b.size for b in (self.position, self.normal, self.color, self.uv, self.index) if b is not None
        )
        #: id of a program's state -> [vertex array, what its instance attributes point at]
        self.vaos: dict[int, list] = {}
        self._centroids: np.ndarray | None = None
        self._centroid_norms: np.ndarray | None = None
        self._face_items: np.ndarray | None = None
        self._sorted_for: tuple[np.ndarray, np.ndarray] | None = None  # (eye, linear) of the order
        self._reordered = False  # the index buffer holds a blended object's order

    @property
    def mesh_ref(self):
        """The weak reference to the Mesh these buffers hold."""
        return self.source_ref

    def sort_front_to_back(self, eye_local: np.ndarray, linear: np.ndarray) -> None:
        """Reorder the index buffer nearest triangle first, for an eye at `eye_local` (mesh
        space, relative to the centre) and the object's 3x3 `linear` part (distances are
        measured in the world).

        The depth test then rejects hidden fragments before they are shaded (early depth),
        which on llvmpipe saves about a third of a Phong frame. Only the order of draws
        changes, not what is visible. Done again only when the eye has moved more than
        SORT_TOLERANCE of its distance since the last sort, and only for meshes small enough
        that the sort costs less than it saves.
        """
        if len(self.faces) > SORT_LIMIT:
            self.restore_order()
            return
        eye = np.asarray(eye_local, dtype=np.float64)
        last = self._sorted_for
        if last is not None and np.asarray(linear, dtype=np.float64).tobytes() == last[1].tobytes():
            (x, y, z), (a, b, c) = eye.tolist(), last[0].tolist()  # plain floats: every frame
            moved = (x - a) ** 2 + (y - b) ** 2 + (z - c) ** 2
            if moved <= SORT_TOLERANCE**2 * (a * a + b * b + c * c):
                return
        self.index.orphan()  # new storage: writing into the last frame's costs a frame's wait
        self.index.write(self._face_rows()[nearest_first(self._distances(eye, linear))])
        self._sorted_for = (eye, np.array(linear, dtype=np.float64))
        self._reordered = False

    def _distances(self, eye: np.ndarray, linear: np.ndarray) -> np.ndarray:
        """(F,) float32 keys in the order of each triangle's squared world distance from the
        eye (its centroid's). Under a rotation times a uniform scale (most placements) the
        order is that of the mesh-space distances, |c|^2 - 2 c.e up to a constant: one
        product with the eye instead of a 3 x 3 one per triangle."""
        if self._centroids is None:
            self._centroids = self.local[self.faces].mean(axis=1)
            self._centroid_norms = np.einsum("ij,ij->i", self._centroids, self._centroids)
        lin = np.asarray(linear, dtype=np.float64)
        gram = lin.T @ lin
        if np.allclose(gram, np.eye(3) * gram[0, 0], rtol=1e-9, atol=1e-12 * abs(gram[0, 0])):
            return self._centroid_norms - self._centroids @ (2.0 * eye).astype("f4")
        d = (self._centroids - eye.astype("f4")) @ lin.astype("f4").T
        return np.einsum("ij,ij->i", d, d)

    def _face_rows(self) -> np.ndarray:
        """The faces as one 12-byte item a triangle (gathered in one pass, not three)."""
        if self._face_items is None:
            self._face_items = self.faces.view(np.dtype((np.void, 12))).reshape(-1)
        return self._face_items

    def sort_back_to_front(self, eye_local: np.ndarray, linear: np.ndarray) -> None:
        """Reorder the index buffer farthest triangle first (by the distance of its centroid
        in the world; equal ones in the mesh's order), for one blended object (section 14).
        The front-to-back order is forgotten: the next opaque draw sorts again."""
        if self._centroids is None:
            self._centroids = self.local[self.faces].mean(axis=1)
            self._centroid_norms = np.einsum("ij,ij->i", self._centroids, self._centroids)
        # The distances as the oracle takes them (its blend order), not `_distances`' shortcut.
        d = (self._centroids - np.asarray(eye_local, "f4")) @ np.asarray(linear, "f4").T
        self.index.orphan()
        self.index.write(self._face_rows()[farthest_first(np.einsum("ij,ij->i", d, d))])
        self._sorted_for = None
        self._reordered = True

    def restore_order(self) -> None:
        """The mesh's own triangle order back in the index buffer, where a blended object's
        order replaced it (an opaque draw that is not sorted keeps the mesh's order)."""
        if self._reordered:
            self.index.orphan()
            self.index.write(self.faces)
            self._reordered = False

    def vao(self, state) -> list:
        """[vertex array, bound instance slice] of this mesh for a program's state."""
        slot = self.vaos.get(id(state))
        if slot is None:
            names = state.members
            if "in_position" not in names:
                raise ShaderError(
                    "the program's vertex stage uses no `in vec3 in_position;` "
                    "attribute: glphong feeds vertex positions through it"
                )
            content = [(self.position, "3f", "in_position")]
            if "in_normal" in names:
                content.append((self.normal, "3f", "in_normal"))
            if self.color is not None and "in_color" in names:
                content.append((self.color, "3f", "in_color"))
            if self.uv is not None and "in_uv" in names:
                content.append((self.uv, "2f", "in_uv"))
            if self.uv is not None and "in_tangent" in names:
                if self.tangent is None:  # on first use (only normal-mapped draws read it)
                    mesh = self.source_ref()
                    self.tangent = self.ctx.buffer(mesh.tangents.astype("f4"))
                    self.nbytes += self.tangent.size
                    if self.grew is not None:
                        self.grew(self.tangent.size)
                content.append((self.tangent, "4f", "in_tangent"))
            vao = self.ctx.vertex_array(state.prog, content, index_buffer=self.index, index_element_size=4)
            slot = self.vaos[id(state)] = [vao, None]
        return slot

    def forget_program(self, state) -> None:
        slot = self.vaos.pop(id(state), None)
        if slot is not None:
            slot[0].release()

    def release(self):
        for vao, _ in self.vaos.values():
            vao.release()
        for buf in (self.position, self.normal, self.color, self.uv, self.tangent, self.index):
            if buf is not None:
                buf.release()
        self.vaos.clear()


#: The mat3x2 uniform value of the identity uv transform (an untextured draw's).
IDENTITY_UV_UNIFORM = (1.0, 0.0, 0.0, 1.0, 0.0, 0.0)


def uv_uniform(matrix: np.ndarray, wrap) -> tuple[float, ...]:
    """The 6 floats (column-major, as GLSL's mat3x2 holds them) that take a mesh's uv to the
    uv a `TextureObject` is sampled at: the texture's 2 x 3 `matrix`, its row halved on an
    axis that wraps by mirror (stored twice)."""
    m = np.asarray(matrix, dtype=np.float64) * np.array([[0.5 if w == "mirror" else 1.0] for w in wrap])
    return tuple(float(x) for x in m.T.ravel())


def with_opaque_alpha(level: np.ndarray) -> np.ndarray:
    """(h, w, 4): the (h, w, 3) float `level` with an alpha of 1."""
    return np.concatenate([level, np.ones(level.shape[:2] + (1,), level.dtype)], axis=2)


class TextureObject:
    """A `Texture` on the GPU: filter LINEAR_MIPMAP_LINEAR over the texture's own mip pyramid
    (`Texture.pyramid`, uploaded level by level, so that both renderers filter the same
    levels), or LINEAR where it has none (`mipmaps=False`); repeat or clamp-to-edge per axis;
    an axis that wraps by mirror is stored twice, mirrored, and sampled at half its
    coordinate with repeat (what GL_MIRRORED_REPEAT gives, which moderngl does not expose),
    its pyramid made from the doubled image. Float RGB texels are uploaded as RGBA32F with an
    alpha of 1 (llvmpipe samples them faster than RGB32F), uint8 ones as they are.
    `uv_transform` is the value of the programs' mat3x2 uniform for it (`uv_uniform`)."""

    source_ref: Any

    def __init__(self, ctx, texture: Texture):
        import moderngl

        from ..material import mip_pyramid

        image = texture.image
        wrap_s, wrap_t = texture.wrap
        if wrap_s == "mirror":
            image = np.concatenate([image, image[:, ::-1]], axis=1)
        if wrap_t == "mirror":  # the copy above in GL's rows (v up), so below it in these
            image = np.concatenate([image[::-1], image], axis=0)
        limit = int(ctx.info.get("GL_MAX_TEXTURE_SIZE") or 16384)
        if max(image.shape[:2]) > limit:
            raise InvalidValueError(
                f"texture: expected at most {limit} texels a side on this GL context (an axis that "
                f"wraps by mirror is stored twice), got {texture.width}x{texture.height} with wrap "
                f"{texture.wrap}"
            )
        if not texture.mipmaps:
            levels = [image]
        elif image is texture.image:
            levels = texture.pyramid()
        else:
            levels = mip_pyramid(image)
        dtype = "f1" if image.dtype == np.uint8 else "f4"
        if dtype == "f4" and image.shape[2] == 3:
            # llvmpipe fetches 12-byte RGB32F texels about a third slower than RGBA32F ones;
            # alpha 1 is what GL reads from an RGB texture, so the samples are the same.
            levels = [with_opaque_alpha(level) for level in levels]
        comps = levels[0].shape[2]
        # GL's first row is the bottom one (v = 0).
        first = np.ascontiguousarray(levels[0][::-1])
        self.gl = ctx.texture(
            (first.shape[1], first.shape[0]), comps, first.tobytes(), alignment=1, dtype=dtype
        )
        if len(levels) > 1:
            self.gl.build_mipmaps(0, len(levels) - 1)  # allocates the levels; ours replace GL's
            for i, level in enumerate(levels[1:], start=1):
                self.gl.write(np.ascontiguousarray(level[::-1]).tobytes(), level=i, alignment=1)
            self.gl.filter = (moderngl.LINEAR_MIPMAP_LINEAR, moderngl.LINEAR)
        else:
            self.gl.filter = (moderngl.LINEAR, moderngl.LINEAR)
        self.gl.repeat_x = wrap_s != "clamp"
        self.gl.repeat_y = wrap_t != "clamp"
        self.uv_transform = uv_uniform(texture.uv_transform, texture.wrap)
        self.nbytes = sum(level.nbytes for level in levels)

    @property
    def texture_ref(self):
        """The weak reference to the Texture this holds."""
        return self.source_ref

    def release(self):
        self.gl.release()


class ProgramState:
    """A compiled program, its active attributes and uniforms by name, and the value each
    uniform was last given (so that a frame writes only the uniforms that changed)."""

    def __init__(self, prog, key: tuple):
        self.prog = prog
        self.key = key
        self.members: dict[str, Any] = {name: prog[name] for name in prog}
        self.values: dict[str, Any] = {}

    def set(self, name: str, value) -> None:
        """Give uniform `name` `value` (bytes, written as they are, or what moderngl packs),
        unless it has it already or the program does not use it."""
        member = self.members.get(name)
        if member is None or self.values.get(name, _UNSET) == value:
            return
        if isinstance(value, bytes):
            member.write(value)
        else:
            member.value = value
        self.values[name] = value

    def set_array(self, name: str, value: bytes, count: int) -> None:
        """`set` for an array of `count` elements packed in `value`, of which the program may
        use only the first ones (the compiler drops the elements no code reads)."""
        member = self.members.get(name)
        if member is not None and member.array_length < count:
            value = value[: len(value) // count * member.array_length]
        self.set(name, value)

    def release(self) -> None:
        self.prog.release()


_UNSET = object()
