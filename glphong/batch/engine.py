"""The local batch engine: models to views on disk, in this process or in worker processes.

One model is rendered by `render_model`: its views drawn one after another by one warm
`Renderer` while a pool of threads encodes and writes the frames before (zlib releases the
GIL, so encoding overlaps the next draw). Worker processes (``workers > 1``) each hold their
own Renderer, on their own EGL device, and take models from a queue; a process per worker,
never threads sharing a GL context.
"""

from __future__ import annotations

import collections
import contextlib
import functools
import json
import os
import sys
import time
from collections.abc import Iterator, Sequence
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, Callable, Union

from .. import validate as _v
from ..errors import GlphongError, InvalidValueError
from ..frames import Frame
from ..renderer import BACKENDS, SHADINGS, Renderer
from ..scene import Camera, DirectionalLight, Light, PointLight, Scene, SpotLight
from .channels import (
    IDS_FILE,
    add_channel_files,
    channel_paths,
    check_depth_format,
    check_outputs,
    depth_png_scale,
    draw_frame,
    encode_channels,
    frame_complete,
    id_table,
)
from .datasets import check_dataset_options, dataset_files, files_done
from .devices import resolve_device
from .folders import model_folder, safe_name
from .inputs import ModelJob, find_models, model_jobs, unique_names  # noqa: F401  (the batch's API)
from .settings import SETTINGS_FILE, check_resume, model_settings, settings_bytes
from .views import DEFAULT_FOV, View, transforms
from .writing import (
    DEFAULT_PNG_LEVEL,
    FolderWriter,
    remove_stale_temporaries,
    write_json,
)

PathLike = Union[str, "os.PathLike[str]"]


@dataclass(frozen=True)
class BatchOptions:
    """How every frame of a batch is drawn and written. width, height: pixels; shading: a
    mode, or None for the model's own (a scene file's) or "phong"; fov: vertical field of
    view in degrees where a view has none; samples: GPU multisampling; outputs: channels
    (see `channels`); depth_format: "npy" (float32) or "png" (16-bit) depth files;
    png_level: zlib level 0-9; resume: skip frames already complete on disk (and refuse a
    folder made with other settings, `settings.check_resume`); threads: encoding threads per
    worker (0: as many as the machine has cores, at most 4); lights: `PointLight`s and
    `DirectionalLight`s in world space for every model, or None for each model's own lights
    fixed in the world (`world_fixed_lights`); added_lights: world-space lights added to those
    (``--sun`` adds, as on `glphong render`; ``--light`` replaces); shadows: every light casts
    shadows (``--shadows``, docs/conventions.md section 13). split, seed, annotations,
    bop_unit, randomize, randomize_ranges, backgrounds: the files for training
    (`datasets.check_dataset_options`, docs/datasets.md)."""

    width: int = 512
    height: int = 512
    shading: str | None = None
    fov: float = DEFAULT_FOV
    samples: int = 1
    backend: str = "auto"
    shader_dir: str | None = None
    outputs: tuple[str, ...] = ("color",)
    depth_format: str = "npy"
    png_level: int = DEFAULT_PNG_LEVEL
    resume: bool = False
    threads: int = 0
    lights: tuple[Light, ...] | None = None
    added_lights: tuple[Light, ...] = ()
    split: tuple[float, float, float] | None = None
    seed: int = 0
    annotations: tuple[str, ...] = ()
    bop_unit: str = "m"
    randomize: tuple[str, ...] = ()
    randomize_ranges: Any = None
    backgrounds: str | None = None
    shadows: bool = False

    def __post_init__(self):
        object.__setattr__(self, "width", _v.integer("width", self.width, low=1))
        object.__setattr__(self, "height", _v.integer("height", self.height, low=1))
        if self.shading is not None and not isinstance(self.shading, str):
            raise InvalidValueError(f"shading: expected a shading mode name, got {self.shading!r}")
        if self.shader_dir is None and self.shading is not None:
            _v.choice("shading", self.shading, SHADINGS)
        object.__setattr__(
            self, "fov", _v.real("fov", self.fov, low=0, high=180, low_open=True, high_open=True)
        )
        object.__setattr__(self, "samples", _v.integer("samples", self.samples, low=1))
        _v.choice("backend", self.backend, BACKENDS)
        object.__setattr__(self, "outputs", tuple(check_outputs(self.outputs)))
        check_depth_format(self.depth_format, self.outputs)
        object.__setattr__(
            self, "png_level", _v.integer("png_level (--png-level)", self.png_level, low=0, high=9)
        )
        object.__setattr__(self, "threads", _v.integer("threads", self.threads, low=0))
        if self.lights is not None:
            object.__setattr__(self, "lights", _world_lights("lights (--light)", self.lights))
        object.__setattr__(self, "added_lights", _world_lights("added_lights (--sun)", self.added_lights))
        check_dataset_options(self)
        if not isinstance(self.shadows, bool):
            raise InvalidValueError(f"shadows (--shadows): expected True or False, got {self.shadows!r}")

    @property
    def encode_threads(self) -> int:
        return self.threads or max(1, min(4, os.cpu_count() or 1))


@dataclass
class BatchResult:
    """What a batch did: one manifest record per model handled, and the totals."""

    records: list[dict] = field(default_factory=list)
    views: int = 0
    rendered: int = 0
    seconds: float = 0.0

    @property
    def failed(self) -> list[dict]:
        return [r for r in self.records if r["status"] != "ok"]

    def summary(self) -> str:
        rate = self.rendered / self.seconds if self.seconds > 0 else 0.0
        skipped = sum(r["views"] - r["rendered"] for r in self.records if r["status"] == "ok")
        return (
            f"{len(self.records)} models, {self.rendered} views rendered"
            + (f" ({skipped} already done)" if skipped else "")
            + f", {len(self.failed)} failed, {rate:.1f} views/s, {self.seconds:.1f} s"
        )


# -- models -----------------------------------------------------------------------------------------


def _world_lights(name: str, lights) -> tuple[Light, ...]:
    """`lights` as a tuple of world-space point, spot and directional lights, else a one-line error."""
    if isinstance(lights, (PointLight, SpotLight, DirectionalLight)) or not hasattr(lights, "__iter__"):
        raise InvalidValueError(f"{name}: expected a sequence of lights, got {lights!r}")
    lights = tuple(lights)
    for i, light in enumerate(lights):
        if not isinstance(light, (PointLight, SpotLight, DirectionalLight)) or light.space != "world":
            raise InvalidValueError(
                f"{name.replace(' ', f'[{i}] ', 1)}: expected a world-space PointLight, SpotLight or "
                f"DirectionalLight, got {light!r}"
            )
    return lights


def load_model(
    path: PathLike,
    lights: Sequence[Light] | None = None,
    added_lights: Sequence[Light] = (),
    shadows: bool = False,
) -> tuple[Scene, str | None]:
    """(the scene a batch draws for `path`; the shading a scene file names, or None). The
    scene `glphong render` draws (a mesh file with its default framing and rig, a course or
    scene file with its own camera and lights) with its lights fixed in the world
    (`world_fixed_lights`), or lit by `lights` (world space) instead where given, and
    `added_lights` added to them; with `shadows`, every light casting shadows."""
    shading = None
    if str(path).lower().endswith(".toml"):
        from ..scenefile import read_scene_file

        read = read_scene_file(path)
        scene, shading = read.scene, read.shading
    else:
        from ..loader import load_scene

        scene = load_scene(path)
    scene = world_fixed_lights(scene, lights)
    if added_lights:
        scene = replace(scene, lights=tuple(scene.lights) + tuple(added_lights))
    if shadows:
        scene = replace(scene, lights=tuple(replace(light, shadow=True) for light in scene.lights))
    return scene, shading


def world_fixed_lights(scene: Scene, lights: Sequence[Light] | None = None) -> Scene:
    """`scene` lit by `lights`, or, where None, by its own lights with every camera-fixed one
    (a mesh file's default rig) placed in the world once, as `scene.camera` (the model's own
    framing) sees it: the lights of a dataset stay where they are while its views move round."""
    return replace(scene, lights=scene.world_lights() if lights is None else tuple(lights))


def view_cameras(scene: Scene, views: Sequence[View], options: BatchOptions) -> list[Camera]:
    """The camera of each view for `scene`'s mesh at the batch's size and field of view."""
    return [v.camera(scene, options.width, options.height, options.fov) for v in views]


def open_renderer(options: BatchOptions, device_index: int | None = None) -> Renderer:
    """A Renderer for a batch worker, on `device_index` (or the one CUDA_VISIBLE_DEVICES
    names, see `devices.resolve_device`)."""
    device = None if options.backend in ("cpu", "osmesa") else resolve_device(device_index)
    return Renderer(
        options.backend, shader_dir=options.shader_dir, device_index=device, samples=options.samples
    )


# -- one model ------------------------------------------------------------------------------------


class FrameWriter:
    """Encodes and writes frames on a pool of threads while the caller draws the next ones.
    At most `depth` frames wait at once (memory stays flat); errors surface on the next call."""

    def __init__(self, pool: ThreadPoolExecutor, depth: int, write: Callable[[str, bytes], None]):
        self.pool, self.depth, self.write = pool, depth, write
        self.pending: collections.deque[Future] = collections.deque()

    def submit(
        self,
        frame,
        paths: dict[str, str],
        level: int,
        depth_scale: float | None = None,
        then: Callable[[], None] | None = None,
    ) -> None:
        """Encode the channels of `frame` into `paths` ({channel: file}, `channel_paths`), then
        run `then` on the same thread (the frame's dataset files: one task a frame)."""
        self.run(functools.partial(self._encode_and_write, frame, paths, level, depth_scale, then))

    def run(self, work: Callable[[], None]) -> None:
        """Run `work` on a writing thread, as a frame is."""
        self.pending.append(self.pool.submit(work))
        while len(self.pending) > self.depth or (self.pending and self.pending[0].done()):
            self.pending.popleft().result()

    def _encode_and_write(self, frame, paths, level, depth_scale, then) -> None:
        # Every file of the frame is encoded before the first is written.
        for name, data in encode_channels(frame, paths, level, depth_scale).items():
            self.write(paths[name], data)
        if then is not None:
            then()

    def finish(self) -> None:
        """Wait for every frame handed over; raise the first error."""
        while self.pending:
            self.pending.popleft().result()

    def abandon(self) -> None:
        """Drop frames not started; wait (milliseconds) for those being written, so that
        each file is whole or absent when this returns."""
        for f in self.pending:
            f.cancel()
        for f in self.pending:
            if not f.cancelled():
                with contextlib.suppress(BaseException):
                    f.result()
        self.pending.clear()


def _error_text(exc: BaseException) -> str:
    return str(exc) if isinstance(exc, GlphongError) else f"{type(exc).__name__}: {exc}"


def model_done(folder: Path, n_views: int, options: BatchOptions) -> bool:
    """Whether `folder` holds a finished model of `n_views` frames (its transforms.json for
    this size and all its frames' files), which --resume skips without loading the model."""
    try:
        doc = json.loads((folder / "transforms.json").read_text())
    except (OSError, ValueError):
        return False
    if (doc.get("w"), doc.get("h"), len(doc.get("frames", ()))) != (options.width, options.height, n_views):
        return False
    frames = all(frame_complete(folder, i, options.outputs, options.depth_format) for i in range(n_views))
    return frames and files_done(folder, options)


def model_record(job: ModelJob, views: int, error: str | None = None) -> dict[str, Any]:
    """A model's manifest line before its frames are counted: "ok" with nothing rendered, or
    "failed" with `error`."""
    return {
        "input": job.path,
        "output": job.name,
        "views": views,
        "rendered": 0,
        "seconds": 0.0,
        "status": "ok" if error is None else "failed",
        "error": error,
    }


def render_model(
    job: ModelJob,
    views: Sequence[View],
    options: BatchOptions,
    renderer: Renderer,
    pool: ThreadPoolExecutor,
    write: Callable[[str, bytes], None] | None = None,
    out_dir: Path | None = None,
    todo: Sequence[int] | None = None,
    progress: Callable[[int], None] = lambda n: None,
) -> dict:
    """Render every view of one model and write its frames and transforms.json; its manifest
    record (input, output, views, rendered, seconds, status, error). A failure of the model
    (unreadable, no triangles, NaN vertices, a draw error) is recorded, not raised; Ctrl-C
    (KeyboardInterrupt) is raised once the frames being written are whole.

    write(rel_path, bytes) stores a file of the model (default: atomically under
    out_dir/job.name); todo: the frame indices to draw (default: all, or with options.resume
    those not complete on disk). progress(n) is called as frames are handed to the writer."""
    start = time.perf_counter()
    record = model_record(job, len(views))
    try:
        folder = None if out_dir is None else model_folder(out_dir, job.name)
    except InvalidValueError as exc:
        record.update(status="failed", error=str(exc))
        return record
    if write is None:
        if folder is None:
            raise InvalidValueError("render_model: expected out_dir or write")
        write = FolderWriter(folder)
    settings = model_settings(job.path, views, options)
    if folder is not None:
        remove_stale_temporaries(folder)  # a killed run's; the folder's lock says none is live
    if todo is None:
        todo = range(len(views))
        if options.resume and folder is not None:
            check_resume(folder, settings)
            if model_done(folder, len(views), options):
                progress(len(views))
                record["seconds"] = round(time.perf_counter() - start, 3)
                return record
            todo = [i for i in todo if not frame_complete(folder, i, options.outputs, options.depth_format)]
    progress(len(views) - len(todo))
    writer = FrameWriter(pool, 2 * options.encode_threads, write)
    try:
        scene, file_shading = load_model(job.path, options.lights, options.added_lights, options.shadows)
        shading = options.shading or file_shading or "phong"
        cameras = view_cameras(scene, views, options)
        outputs, depth_format = options.outputs, options.depth_format
        write(SETTINGS_FILE, settings_bytes(settings))  # before any frame: what --resume compares
        if "object_id" in outputs:
            write(IDS_FILE, (json.dumps(id_table(scene, job.path), indent=1) + "\n").encode())
        scale = depth_png_scale(scene, cameras) if "depth" in outputs and depth_format == "png" else None
        # the files for training (splits, annotations) and --randomize (`datasets`)
        extras = dataset_files(options, job.path, scene, cameras, write, renderer, shading, name=job.name)
        writer.write = extras.tee(writer.write)
        draw_outputs, wanted = extras.draw_outputs(outputs), set(todo)
        for i in range(len(views)) if extras.every_frame else todo:
            view = extras.scene(i, replace(scene, camera=cameras[i]))
            frame = extras.finish_frame(i, draw_frame(renderer, view, shading, draw_outputs))
            work = extras.frame_work(i, frame, written=i in wanted)
            if i in wanted:
                files = channel_paths(i, outputs, depth_format)
                writer.submit(frame, files, options.png_level, scale, then=work)
                record["rendered"] += 1
                progress(1)
            elif work is not None:
                writer.run(work)
        writer.finish()
        paths = [channel_paths(i, outputs)["color"] for i in range(len(views))]
        doc = extras.add_records(add_channel_files(transforms(cameras, paths), outputs, depth_format, scale))
        write("transforms.json", (json.dumps(doc, indent=1) + "\n").encode())
        extras.finish(doc)
    except KeyboardInterrupt:
        writer.abandon()
        raise
    except Exception as exc:
        writer.abandon()
        record.update(status="failed", error=_error_text(exc))
    record["seconds"] = round(time.perf_counter() - start, 3)
    return record


def iter_frames(
    scene: Scene,
    cameras: Sequence[Camera],
    shading: str = "phong",
    *,
    renderer: Renderer | None = None,
    outputs: Sequence[str] = ("color",),
    randomize: Sequence[str] | str = (),
    randomize_ranges: Any = None,
    backgrounds: PathLike | None = None,
    seed: int = 0,
    model: PathLike = "",
) -> Iterator[tuple[int, Camera, object]]:
    """Yield (index, camera, frame) for each camera, drawing the next frame only when asked:
    frame is the (H, W, 3) uint8 colour image (row 0 on top), or a `glphong.Frame` of
    `outputs` (colour uint8) where more than colour is asked for (`channels.draw_frame`).
    Nothing is written. Uses `renderer`, or one of its own closed at the end.

    randomize, randomize_ranges, backgrounds, seed: each view's lights, materials and
    background drawn as `glphong batch --randomize` draws them (`BatchOptions`' fields of those
    names; docs/datasets.md), the draws seeded by `seed`, the output name a batch gives `model`
    (the model's file: its stem, made safe), as the batch seeds its views by its output names,
    and the view's index: view k of a model is the image the batch writes for it."""
    from .randomize import check_randomize

    options = BatchOptions(
        outputs=tuple(check_outputs(outputs)),
        randomize=check_randomize(randomize),
        randomize_ranges=randomize_ranges,
        backgrounds=None if backgrounds is None else str(backgrounds),
        seed=seed,
    )
    cameras = list(cameras) if options.randomize else cameras
    name = safe_name(Path(str(model)).stem)  # the output name a batch of this one model gives it
    randomizer = _randomizer(options, name, scene, len(cameras)) if options.randomize else None
    own = renderer is None
    r = Renderer() if renderer is None else renderer
    try:
        yield from _frames(r, scene, cameras, shading, options.outputs, randomizer)
    finally:
        if own:
            r.close()


def _randomizer(options: BatchOptions, name: str, scene: Scene, n_views: int):
    """The `randomize.Randomizer` of the views of the model whose output name is `name`,
    seeded as `render_model` seeds them."""
    from .randomize import Randomizer

    return Randomizer(options, name, scene, n_views)


def _frames(
    r: Renderer, scene: Scene, cameras: Sequence[Camera], shading: str, outputs: Sequence[str], randomizer
) -> Iterator[tuple[int, Camera, object]]:
    """`iter_frames`' frames of `scene` from `cameras` on `r`, each randomised by
    `randomizer` (a `randomize.Randomizer`, or None) as `render_model` draws it."""
    outputs = tuple(outputs)
    draw = outputs + ("alpha",) if randomizer is not None and randomizer.needs_alpha else outputs
    for i, cam in enumerate(cameras):
        view = replace(scene, camera=cam)
        if randomizer is None:
            yield i, cam, draw_frame(r, view, shading, outputs)
            continue
        frame = randomizer.finish_frame(i, draw_frame(r, randomizer.scene(i, view), shading, draw))
        if draw != outputs:  # a background image composited: the channels asked for, as drawn
            frame = frame["color"] if outputs == ("color",) else Frame({k: frame[k] for k in outputs})
        yield i, cam, frame


def iter_models(
    inputs: Sequence[PathLike],
    views: Sequence[View],
    options: BatchOptions | None = None,
    *,
    renderer: Renderer | None = None,
) -> Iterator[tuple[str, int, Camera, object]]:
    """Yield (model name, index, camera, frame) for every view of every model `inputs` name
    (see `find_models`), framed, lit and randomised (options.randomize, randomize_ranges,
    backgrounds, seed) as `render_models` does, without writing anything: frame as
    `iter_frames` yields it for `options.outputs`, view k of a model the image the batch
    writes for it. A model that cannot be read raises its error."""
    options = options or BatchOptions()
    own = renderer is None
    r = open_renderer(options) if renderer is None else renderer
    try:
        for job in model_jobs(inputs):
            scene, file_shading = load_model(job.path, options.lights, options.added_lights, options.shadows)
            cameras = view_cameras(scene, views, options)
            randomizer = _randomizer(options, job.name, scene, len(cameras)) if options.randomize else None
            shading = options.shading or file_shading or "phong"
            for i, cam, frame in _frames(r, scene, cameras, shading, options.outputs, randomizer):
                yield job.name, i, cam, frame
    finally:
        if own:
            r.close()


# -- many models, in this process or in worker processes ------------------------------------------


def manifest_name(shard: tuple[int, int] | None) -> str:
    return "manifest.jsonl" if shard is None else f"manifest-{shard[0]}-of-{shard[1]}.jsonl"


class _Progress:
    """A tqdm bar over views on a terminal (views/s, time left), nothing otherwise."""

    def __init__(self, total: int, quiet: bool):
        self.bar = None
        if not quiet and sys.stderr.isatty():
            from tqdm import tqdm

            try:
                width = os.get_terminal_size(sys.stderr.fileno()).columns
            except OSError:
                width = 0
            # A pseudo-terminal of unknown width reports 0 columns: tqdm would then draw nothing.
            self.bar = tqdm(
                total=total,
                unit="view",
                smoothing=0.1,
                dynamic_ncols=width > 0,
                ncols=None if width > 0 else 100,
            )

    def __call__(self, n: int) -> None:
        if self.bar is not None and n:
            self.bar.update(n)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


def render_views(
    scene: Scene,
    cameras: Sequence[Camera],
    out_dir: PathLike,
    *,
    shading: str = "phong",
    png_level: int = DEFAULT_PNG_LEVEL,
    renderer: Renderer | None = None,
    threads: int = 0,
    outputs: Sequence[str] = ("color",),
    depth_format: str = "npy",
) -> Path:
    """Render `scene` from each camera into out_dir/images/00000.png ... (and the other
    channels of `outputs` beside them, with ids.json where object ids are asked for, see
    `channels`) and write out_dir/transforms.json for them; returns out_dir. Uses `renderer`
    (or one of its own)."""
    cameras = list(cameras)
    if not cameras:
        raise InvalidValueError("cameras: expected at least one camera, got none")
    options = BatchOptions(
        png_level=png_level, threads=threads, outputs=tuple(outputs), depth_format=depth_format
    )
    outputs = options.outputs
    scale = depth_png_scale(scene, cameras) if "depth" in outputs and depth_format == "png" else None
    folder = Path(out_dir)
    folder.mkdir(parents=True, exist_ok=True)
    write = FolderWriter(folder)
    own = renderer is None
    r = Renderer() if renderer is None else renderer
    try:
        with ThreadPoolExecutor(options.encode_threads) as pool:
            writer = FrameWriter(pool, 2 * options.encode_threads, write)
            try:
                for i, cam in enumerate(cameras):
                    frame = draw_frame(r, replace(scene, camera=cam), shading, outputs)
                    writer.submit(frame, channel_paths(i, outputs, depth_format), png_level, scale)
                writer.finish()
            except BaseException:
                writer.abandon()
                raise
        if "object_id" in outputs:
            write(IDS_FILE, (json.dumps(id_table(scene), indent=1) + "\n").encode())
        paths = [channel_paths(i, ("color",))["color"] for i in range(len(cameras))]
        write_json(
            folder / "transforms.json",
            add_channel_files(transforms(cameras, paths), outputs, depth_format, scale),
        )
    finally:
        if own:
            r.close()
    return folder
