"""GLSL program loading: ``#include`` resolution, per-program defines, and compile or link
errors turned into `ShaderError` that name the file and line (as glslViewer does).

A shading mode NAME is the files ``NAME.vert`` and ``NAME.frag`` (and ``NAME.geom`` where
present) in the first shader folder that has ``NAME.vert``; includes are looked up next to
the including file, then in each shader folder in turn, and only files inside the shader
folders are ever read (after resolving symlinks): an include that names anything else is
refused with an error that names the include as written and nothing of the file system.
"""

from __future__ import annotations

import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

from ..errors import ShaderError

_INCLUDE = re.compile(r'^\s*#\s*include\s+[<"]([^">]+)[">]\s*$')
_VERSION = re.compile(r"^\s*#\s*version\b")
#: Mesa: "0:12(5): error: ...";  NVIDIA: "0(12) : error C0000: ..."; AMD/others: "ERROR: 0:12: ..."
_LOG_LINE = re.compile(r"(?:ERROR:\s*|WARNING:\s*)?(\d+)[:(](\d+)\)?(?:\(\d+\))?\s*:?\s*(.*)")
#: Source strings (and so files) per program: a safe bound on include nesting.
_MAX_FILES = 256
#: The most bytes one stage may read, counting every included file each time it is included
#: (the tweak page's limit on one source, so an include cannot go past it).
MAX_PROGRAM_BYTES = 256 * 1024
STAGES = (("vertex_shader", "vert"), ("geometry_shader", "geom"), ("fragment_shader", "frag"))


def builtin_shader_dir() -> Path:
    """The folder of the built-in programs: ``glphong/shaders`` in a wheel, ``shaders/`` at the
    top of a checkout (editable install)."""
    here = Path(__file__).resolve().parent.parent
    for candidate in (here / "shaders", here.parent / "shaders"):
        if (candidate / "lighting.glsl").is_file():
            return candidate
    raise ShaderError(
        f"the built-in GLSL programs are missing: looked for lighting.glsl in "
        f"{here / 'shaders'} and {here.parent / 'shaders'}; reinstall glphong"
    )


@dataclass
class Source:
    """One stage's preprocessed text, and for each of its lines the file and line it came from.

    No ``#line`` directives are emitted: drivers differ in which source-string number they
    report (Mesa gives 0 for semantic errors whatever ``#line`` said), so messages are mapped
    back through this table by the line number alone.
    """

    text: str
    files: list[str]
    origins: list[tuple[int, int]]  # per output line: (index into files, line in that file)

    def locate(self, line: int) -> tuple[str, int]:
        """(file, line) of output line `line` (1-based)."""
        if 1 <= line <= len(self.origins):
            index, original = self.origins[line - 1]
            return self.files[index], original
        return self.files[0], line


def preprocess(
    path: Path, search_dirs: Sequence[Path], defines: Mapping[str, object], max_bytes: int = MAX_PROGRAM_BYTES
) -> Source:
    """Read `path`, inline its ``#include`` lines, add `defines` after ``#version``.

    An include is looked up in the shader folders in order (so a folder of your own can
    replace the built-in ``lighting.glsl`` for every program), then next to the including file;
    it must resolve (symlinks followed) to a file inside one of `search_dirs`. `max_bytes`: the
    most UTF-8 bytes the stage may read, every included file counted each time.
    """
    files: list[str] = []
    out: list[str] = []
    origins: list[tuple[int, int]] = []
    state = {"defined": not defines, "bytes": 0}
    roots = [Path(d).resolve() for d in search_dirs]

    def emit(file: Path, stack: tuple[Path, ...]):
        if len(files) >= _MAX_FILES:
            raise ShaderError(f"{file}: too many included files (more than {_MAX_FILES})", file=str(file))
        index = len(files)
        files.append(str(file))
        try:
            with open(file, "rb") as fh:
                data = fh.read(max_bytes - state["bytes"] + 1)
            state["bytes"] += len(data)
            if state["bytes"] > max_bytes:
                raise ShaderError(
                    f"{path}: the program is over the limit of {max_bytes} bytes "
                    f"(counting every included file)",
                    file=str(path),
                )
            lines = data.decode("utf-8").splitlines()
        except (OSError, UnicodeDecodeError) as exc:
            raise ShaderError(f"{file}: cannot read the shader: {exc}", file=str(file)) from None
        if index == 0 and not any(_VERSION.match(line) for line in lines):
            add_defines(index, 1)
        for number, line in enumerate(lines, start=1):
            m = _INCLUDE.match(line)
            if m:
                target = _find_include(m.group(1), file, roots)
                if target is None:
                    raise ShaderError(
                        f'{file}:{number}: #include "{m.group(1)}" not found: an '
                        f"include names a file inside the shader folders",
                        file=str(file),
                        line=number,
                    )
                if target in stack:
                    raise ShaderError(
                        f'{file}:{number}: #include "{m.group(1)}" includes itself',
                        file=str(file),
                        line=number,
                    )
                # Keeps the line for a reader of the text; never the word moderngl would
                # expand again on its own.
                out.append(f"// included: {m.group(1)}")
                origins.append((index, number))
                emit(target, stack + (target,))
                continue
            out.append(line)
            origins.append((index, number))
            if index == 0 and _VERSION.match(line):
                add_defines(index, number)

    def add_defines(index: int, number: int):
        if not state["defined"]:
            state["defined"] = True
            for name, value in defines.items():
                out.append(f"#define {name} {value}")
                origins.append((index, number))

    emit(path.resolve(), (path.resolve(),))
    return Source("\n".join(out) + "\n", files, origins)


def _find_include(name: str, including: Path, roots: Sequence[Path]) -> Path | None:
    """The file `name` names, inside one of `roots` (resolved folders), or None: an absolute
    name, one that leaves the folders, a symlink out of them and a missing file alike."""
    if "\x00" in name:
        return None
    for folder in (*roots, including.parent):
        try:
            candidate = (folder / name).resolve()
        except (OSError, RuntimeError, ValueError):  # a symlink loop, say
            continue
        if not any(_inside(candidate, root) for root in roots):
            continue
        try:
            if candidate.is_file():
                return candidate
        except OSError:
            continue
    return None


def _inside(path: Path, root: Path) -> bool:
    return path == root or root in path.parents


def find_program(shading: str, search_dirs: Sequence[Path]) -> dict[str, Path]:
    """The stage files of shading mode `shading`: {"vertex_shader": path, ...}."""
    for folder in search_dirs:
        if (folder / f"{shading}.vert").is_file():
            stages = {}
            for stage, ext in STAGES:
                path = folder / f"{shading}.{ext}"
                if path.is_file():
                    stages[stage] = path
            if "fragment_shader" not in stages:
                raise ShaderError(
                    f"{folder / (shading + '.frag')}: missing (the fragment program "
                    f"of shading mode {shading!r})",
                    file=str(folder / f"{shading}.frag"),
                )
            return stages
    raise ShaderError(f"shading mode {shading!r}: no {shading}.vert in {', '.join(map(str, search_dirs))}")


#: A geometry stage whose line after ``#version`` is ``// only where NAME`` is a stage only of
#: the programs compiled with the define NAME; the others are compiled without it, with NO_GEOMETRY_STAGE
#: defined in their vertex and fragment stages (the built-in flat mode: its geometry stage bends
#: the face normal by a normal map, and without a map the fragment stage finds the face normal
#: itself, which costs llvmpipe less than a geometry stage).
_ONLY_WHERE = re.compile(r"^\s*//\s*only where\s+([A-Za-z_][A-Za-z0-9_]*)\s*$")


def drop_optional_geometry(stages: dict[str, Path], defines: dict[str, object]) -> dict[str, Path]:
    """`stages` without the geometry stage where its line after ``#version`` asks for a define
    `defines` lacks (``// only where NAME``); NO_GEOMETRY_STAGE is then added to `defines`."""
    geometry = stages.get("geometry_shader")
    if geometry is None:
        return stages
    with open(geometry, encoding="utf-8", errors="replace") as fh:
        first = fh.readline()
        if _VERSION.match(first):
            first = fh.readline()
    m = _ONLY_WHERE.match(first)
    if m is None or m.group(1) in defines:
        return stages
    defines["NO_GEOMETRY_STAGE"] = 1
    return {stage: path for stage, path in stages.items() if stage != "geometry_shader"}


def available_modes(search_dirs: Sequence[Path]) -> list[str]:
    """Names of all shading modes found in `search_dirs`."""
    names = set()
    for folder in search_dirs:
        for vert in folder.glob("*.vert"):
            if (folder / f"{vert.stem}.frag").is_file():
                names.add(vert.stem)
    return sorted(names)


def compile_program(
    ctx,
    stages: dict[str, Path],
    search_dirs: Sequence[Path],
    defines: Mapping[str, object],
    max_bytes: int = MAX_PROGRAM_BYTES,
):
    """Compile and link a moderngl program, or raise `ShaderError` naming file and line."""
    import moderngl

    # FRAGMENT_STAGE lets an include hold functions only a fragment stage may compile (dFdx).
    sources = {
        stage: preprocess(
            path,
            search_dirs,
            {**defines, "FRAGMENT_STAGE": 1} if stage == "fragment_shader" else defines,
            max_bytes,
        )
        for stage, path in stages.items()
    }
    try:
        return ctx.program(**{stage: src.text for stage, src in sources.items()})
    except moderngl.Error as exc:
        raise _shader_error(str(exc), sources) from None
    except KeyError as exc:  # moderngl's own #include pass found one in a comment, say
        raise ShaderError(
            f"{', '.join(s.files[0] for s in sources.values())}: {exc.args[0]} "
            f"(an #include left in the text after glphong's own pass)"
        ) from None


def _shader_error(log: str, sources: dict[str, Source]) -> ShaderError:
    """Map a driver's log to the first ``file:line: message``; every message of the log that
    names a line is kept, mapped the same way, in the error's ``diagnostics``: a list of
    (file, line, "error" | "warning", message)."""
    # moderngl's log names the failing stage ("vertex_shader", "fragment_shader", ...).
    stage = next((s for s in sources if s in log), None)
    src = sources.get(stage) if stage else None
    linking = "Linker" in log or "link" in log.lower().split("\n", 1)[0]
    diagnostics: list[tuple[str, int, str, str]] = []
    for raw in log.splitlines():
        m = _LOG_LINE.match(raw.strip())
        if m and src is not None and re.search(r"\b(error|warning)\b", raw, re.I):
            file, line = src.locate(int(m.group(2)))
            severity = "error" if "error" in raw.lower() else "warning"
            message = re.sub(r"^(error|warning):\s*", "", m.group(3).strip(), flags=re.I)
            diagnostics.append((file, line, severity, message))
    first = next((d for d in diagnostics if d[2] == "error"), None)
    if first is not None:
        file, line, _, message = first
        err = ShaderError(f"{file}:{line}: {message}", file=file, line=line, log=log)
    else:
        files = ", ".join(str(p) for s in sources.values() for p in s.files[:1])
        what = "link" if linking else "compile"
        detail = " ".join(line.strip() for line in log.splitlines() if line.strip() and "=====" not in line)
        err = ShaderError(f"{files}: failed to {what}: {detail}", log=log)
    err.diagnostics = diagnostics  # type: ignore[attr-defined]
    return err
