"""The GPU renderer's one instance buffer: every object's model matrix, normal matrix and id,
in the frame's draw order, and the vertex arrays' per-instance attributes pointed at a
group's slice of it (docs/conventions.md section 9: one instanced draw per mesh and
material)."""

from __future__ import annotations

from typing import Any

from ..plan import INSTANCE_FLOATS, FrameView, ObjectPlan


def point_instances(vao, members, buffer, first: int) -> None:
    """Point vertex array `vao`'s per-instance attributes at the instances of `buffer` (rows of
    INSTANCE_FLOATS floats) from `first` on: in_model (4 columns), in_normal_matrix (3) and
    in_object_id, those of them the program (`members`) has."""
    stride = 4 * INSTANCE_FLOATS
    base = first * stride
    attributes = [(members["in_model"].location + c, "4f", 16 * c) for c in range(4)]
    normal = members.get("in_normal_matrix")
    if normal is not None:
        attributes += [(normal.location + c, "3f", 64 + 12 * c) for c in range(3)]
    object_id = members.get("in_object_id")
    if object_id is not None:
        attributes.append((object_id.location, "1f", 100))
    for location, layout, offset in attributes:
        vao.bind(location, "f", buffer, layout, offset=base + offset, stride=stride, divisor=1)


class InstanceBuffer:
    """Written only when the objects, the eye or the draw order changed; grown, never shrunk,
    so a long run makes no new buffers."""

    def __init__(self, ctx) -> None:
        self.ctx = ctx
        self.buffer: Any = None
        self.generation = 0  # counts new buffers (a vertex array's binding names one)
        self._holds: tuple | None = None  # (plan, eye, order) whose instances the buffer holds

    def upload(self, plan: ObjectPlan, view: FrameView) -> None:  # bound
        """The frame's instance data into the buffer (nothing to do when it holds them)."""
        key = (plan, view.eye.tobytes(), view.objects_in_order.tobytes())
        last = self._holds
        if last is not None and last[0] is plan and last[1:] == key[1:]:
            return
        data = view.instance_data(plan)
        if self.buffer is None or self.buffer.size < data.nbytes:
            if self.buffer is not None:
                self.buffer.release()
            self.buffer = self.ctx.buffer(reserve=1 << max(12, (data.nbytes - 1).bit_length()))
            self.generation += 1
        else:
            # New storage under the same buffer (its bindings stay): on llvmpipe, writing into
            # the storage the last frame drew from costs about 2 ms at 512x512.
            self.buffer.orphan()
        self.buffer.write(data)
        self._holds = key

    def bind(self, slot: list, members, first: int) -> None:  # bound
        """Point the per-instance attributes of a vertex array (`slot`: [vertex array, what it
        points at]) at the instances from `first` on: in_model (4 columns), in_normal_matrix
        (3) and in_object_id where the program has them (nothing to do when they point there)."""
        bound = (self.generation, first)
        if slot[1] != bound:
            point_instances(slot[0], members, self.buffer, first)
            slot[1] = bound

    def forget(self, plan: ObjectPlan) -> None:
        """The buffer no longer counts as holding `plan`'s instances (the renderer drops it)."""
        if self._holds is not None and self._holds[0] is plan:
            self._holds = None

    def release(self) -> None:
        if self.buffer is not None:
            self.buffer.release()
        self.buffer = self._holds = None
