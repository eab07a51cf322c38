"""The shader sources a tweak page edits: the files it starts from, the uniforms they declare,
what the linker lets pass but a reader wants to know, and errors in the page's terms (a tab's
name, not the session folder's path)."""

from __future__ import annotations

import contextlib
import re
import threading
from collections.abc import Mapping, Sequence
from pathlib import Path

from ..errors import GlphongError, ShaderError
from .protocol import BUILTIN_UNIFORMS, FRAME_UNIFORMS, MAX_SOURCE_BYTES, MAX_UNIFORMS
from .worker import LimitExceeded

#: Custom uniform types that get a control on the page.
SUPPORTED_UNIFORM_TYPES = ("float", "int", "bool", "vec3")
SHADER_SUFFIXES = (".glsl", ".vert", ".frag", ".geom")
STAGE_SUFFIXES = (".vert", ".geom", ".frag")
#: Earlier good sets kept per mode, to go back to when the good one overruns a limit.
GOOD_HISTORY = 8
#: Programs remembered as having overrun a limit (the oldest forgotten past it).
OVERRAN_KEPT = 64

_DECLARATION = re.compile(
    r"\buniform\s+(?:(?:lowp|mediump|highp)\s+)?(\w+)\s+(\w+)\s*"
    r"(?:\[[^\]]*\])?\s*(?:=\s*([^;]+))?;"
)
_COMMENTS = re.compile(r"//[^\n]*|/\*.*?\*/", re.S)


def initial_sources(shader_dir: str | Path | None = None) -> dict[str, str]:
    """{file name: text} of the built-in programs, with the files of `shader_dir` (if given)
    replacing or adding to them."""
    from ..renderer import builtin_shader_dir

    sources: dict[str, str] = {}
    for folder in [builtin_shader_dir()] + ([Path(shader_dir)] if shader_dir else []):
        for path in sorted(folder.iterdir()):
            if path.is_file() and path.suffix in SHADER_SUFFIXES:
                try:
                    text = path.read_text(encoding="utf-8")
                except UnicodeDecodeError as exc:
                    raise GlphongError(
                        f"{path}: not a text file in UTF-8 (byte {exc.start}: "
                        f"{exc.reason}); the tweak page edits GLSL sources"
                    ) from None
                if len(text.encode("utf-8")) > MAX_SOURCE_BYTES:
                    raise GlphongError(
                        f"{path}: {len(text.encode())} bytes, the tweak page edits "
                        f"sources of at most {MAX_SOURCE_BYTES} bytes"
                    )
                sources[path.name] = text
    return sources


def mode_files(sources: dict[str, str], shading: str) -> list[str]:
    """The editor tabs of a shading mode: the lighting include, then its stages in order."""
    files = ["lighting.glsl"] if "lighting.glsl" in sources else []
    return files + [shading + s for s in STAGE_SUFFIXES if shading + s in sources]


def declared_uniforms(texts: Sequence[str]) -> dict[str, dict]:
    """Uniforms declared in GLSL `texts` (comments ignored): name -> {"type", "default"}, where
    default is the initialiser's value when it is a plain literal, else None."""
    out: dict[str, dict] = {}
    for text in texts:
        for gtype, name, init in _DECLARATION.findall(_COMMENTS.sub(" ", text)):
            out.setdefault(name, {"type": gtype, "default": _literal(gtype, init)})
    return out


def _literal(gtype: str, text: str):
    text = text.strip()
    if not text:
        return None
    try:
        if gtype == "bool":
            return {"true": True, "false": False}.get(text)
        if gtype in ("float", "int"):
            return float(text.rstrip("fF"))
        if gtype == "vec3":
            m = re.fullmatch(r"vec3\s*\(([^)]*)\)", text)
            if m:
                parts = [float(p.strip().rstrip("fF")) for p in m.group(1).split(",")]
                if len(parts) == 1:
                    parts *= 3
                if len(parts) == 3:
                    return parts
    except ValueError:
        pass
    return None


def coerce_uniforms(values: dict, types: dict[str, str]) -> dict:
    """The page's uniform values that fit the current program's declarations (by type)."""
    out = {}
    for name, value in values.items():
        gtype = types.get(name)
        vector = isinstance(value, tuple)
        if gtype == "vec3" and vector:
            out[name] = value
        elif gtype == "bool" and not vector:
            out[name] = bool(value)
        elif gtype == "int" and not vector:
            out[name] = int(round(float(value)))
        elif gtype == "float" and not vector:
            out[name] = float(value)
    return out


_IN_DECLARATION = re.compile(r"^\s*(?:(?:flat|smooth|noperspective)\s+)?in\s+\w+\s+(\w+)\s*;", re.M)
#: After a variable's name: an assignment to it (or to an element or a component of it).
_ASSIGNED = r"\b(\s*\[[^\]]*\])?(\s*\.\s*\w+)?\s*([-+*/]?=)(?!=)"
_OUT_DECLARATION = re.compile(r"^\s*(?:(?:flat|smooth|noperspective)\s+)?out\s+\w+\s+(\w+)\s*;", re.M)


def link_warnings(sources: dict[str, str], shading: str) -> list[dict]:
    """What the linker lets pass but a reader wants to know: each input of a stage that the
    stage before it never declares or never writes (it reads an undefined value). A list
    of {file, line, severity: "warning", message}."""
    stages = [shading + s for s in STAGE_SUFFIXES if shading + s in sources]
    out: list[dict] = []
    for before, after in zip(stages, stages[1:]):
        prev = _COMMENTS.sub(lambda m: re.sub(r"[^\n]", " ", m.group(0)), sources[before])
        text = _COMMENTS.sub(lambda m: re.sub(r"[^\n]", " ", m.group(0)), sources[after])
        declared = set(_OUT_DECLARATION.findall(prev))
        for m in _IN_DECLARATION.finditer(text):
            name = m.group(1)
            if name.startswith("gl_"):
                continue
            line = text.count("\n", 0, m.start(1)) + 1
            if name not in declared:
                what = f"{before} declares no `out` {name}"
            elif not re.search(r"\b" + re.escape(name) + _ASSIGNED, prev):
                what = f"{before} declares `out` {name} but never writes it"
            else:
                continue
            out.append(
                {
                    "file": after,
                    "line": line,
                    "severity": "warning",
                    "message": f"input {name}: {what}, so this stage reads an undefined value",
                }
            )
    return out


def uniform_report(sources: dict[str, str], shading: str, active: dict) -> dict:
    """What the page lists of a compiled program: its custom uniforms (name, type, array
    length, the declared default, whether the page has a control for it), those declared but
    optimised away, the link warnings, and the frame uniforms (u_time, ...) it uses."""
    declared = declared_uniforms([sources[f] for f in mode_files(sources, shading)])
    found = []
    for name, info in sorted(active.items()):
        if name in BUILTIN_UNIFORMS or name in FRAME_UNIFORMS:
            continue
        found.append(
            {
                "name": name,
                "type": info["type"],
                "array_length": info["array_length"],
                "default": declared.get(name, {}).get("default"),
                "supported": info["type"] in SUPPORTED_UNIFORM_TYPES and info["array_length"] == 1,
            }
        )
    unused = sorted(
        n for n in declared if n not in active and n not in BUILTIN_UNIFORMS and n not in FRAME_UNIFORMS
    )
    return {
        "uniforms": found,
        "unused": unused,
        "warnings": link_warnings(sources, shading),
        "frame_uniforms": sorted(n for n in FRAME_UNIFORMS if n in active),
    }


def limit_error(exc: LimitExceeded) -> dict:
    """A compile or a frame over its time or memory limit, as the page shows errors."""
    return {
        "file": None,
        "line": None,
        "message": str(exc),
        "text": f"{exc}; the image keeps the last good program",
        "limit": exc.kind,
        "log": "",
        "diagnostics": [],
    }


def describe_error(exc: ShaderError, folder: Path) -> dict:
    """A ShaderError in the page's terms: the tab's name, not the session `folder`'s path."""
    where = str(folder.resolve())
    path = exc.file or ""
    name = tab_name(path, folder)
    message = str(exc)
    for prefix in (f"{path}:{exc.line}: ", f"{path}: "):
        if path and message.startswith(prefix):
            message = message[len(prefix) :]
            break
    message = message.replace(where + "/", "").replace(where, "(session folder)")
    text = f"{name}:{exc.line}: {message}" if exc.line else (f"{name}: {message}" if name else message)
    diagnostics = [
        {
            "file": tab_name(f, folder),
            "line": line,
            "severity": severity,
            "message": m.replace(where + "/", ""),
        }
        for f, line, severity, m in getattr(exc, "diagnostics", [])[:200]
    ]
    return {
        "file": name or None,
        "line": exc.line,
        "message": message,
        "text": text,
        "log": (exc.log or "")[:8000].replace(where + "/", ""),
        "diagnostics": diagnostics,
    }


def tab_name(path: str, folder: Path) -> str:
    """The editor tab of a file in the session `folder` or among the built-in sources; any
    other path as it is."""
    if path and str(Path(path).resolve().parent) == str(folder.resolve()):
        return Path(path).name
    if path:
        from ..renderer import builtin_shader_dir

        with contextlib.suppress(Exception):
            if Path(path).resolve().parent == builtin_shader_dir():
                return Path(path).name
    return path


def program_key(sources: dict[str, str], shading: str, num_lights: int) -> tuple:
    """What a compiled program is known by: its mode, its light count, its files' texts."""
    return (shading, num_lights, tuple(sorted(sources.items())))


def copied_stages(sources: dict[str, str], source: str, name: str) -> dict[str, str]:
    """Mode `source`'s stage files of `sources`, named for a new mode `name`."""
    return {name + s: sources[source + s] for s in STAGE_SUFFIXES if source + s in sources}


def keep_uniforms(kept: dict, values: dict, current: Mapping) -> None:
    """Record the page's uniform `values` in `kept`, newest last. Bounded: the `current`
    program's uniforms are kept, and of the other names (a mode not shown now, a declaration
    being retyped) only the `MAX_UNIFORMS` set last."""
    for name, value in values.items():
        kept.pop(name, None)
        kept[name] = value
    others = [name for name in kept if name not in current]
    for name in others[: max(0, len(others) - MAX_UNIFORMS)]:
        del kept[name]


class SourceSets:
    """The sources of a session `folder` (the renderer's ``shader_dir``): what is on disk, each
    mode's last good set (compiled and drew a frame within the limits) with the earlier good
    sets to go back to, and the programs that overran a limit, never tried again. A mode
    without a good set yet has the starting sources, `initial`. Safe to call from any thread.
    """

    def __init__(self, folder: Path, initial: dict[str, str]):
        self.folder = folder
        self.initial = dict(initial)
        self._lock = threading.Lock()
        self._on_disk: dict[str, str] = {}
        self._good: dict[str, dict[str, str]] = {}
        self._history: dict[str, list[dict[str, str]]] = {}
        self._overran: dict[tuple, dict] = {}
        self.write(self.initial)

    def good(self, shading: str) -> dict[str, str]:
        """A copy of mode `shading`'s last good set."""
        with self._lock:
            return dict(self._good.get(shading, self.initial))

    def all_good(self) -> dict[str, dict[str, str]]:
        """{mode: its last good set} of the modes that have one."""
        with self._lock:
            return {mode: dict(good) for mode, good in self._good.items()}

    def add_copy(self, source: str, name: str, files: dict[str, str]) -> None:
        """A new mode `name` whose stages `files` (`copied_stages`) are mode `source`'s: its
        good set is `source`'s, renamed, with `files`' text for a stage that set lacks."""
        with self._lock:
            good = dict(self._good.get(source, self.initial))
            good.update({f: good.get(source + f[len(name) :], text) for f, text in files.items()})
            self._good[name] = good

    def drew(self, shading: str, sources: dict[str, str]) -> None:
        """`sources` compiled and drew within the limits: the mode's new good set."""
        with self._lock:
            old = self._good.get(shading)
            if old is not None and old != sources:
                history = self._history.setdefault(shading, [])
                history.append(old)
                del history[:-GOOD_HISTORY]
            self._good[shading] = dict(sources)

    def overran(self, key: tuple) -> dict | None:
        """The error of program `key` if it overran a limit before, else None."""
        with self._lock:
            return self._overran.get(key)

    def mark_overran(self, key: tuple, error: dict) -> None:
        with self._lock:
            self._mark(key, error)

    def good_overran(self, shading: str, num_lights: int, error: dict) -> None:
        """Mode `shading`'s good set overran a limit while drawing: it is never good again,
        and the mode goes back to the good set before it (if it kept one)."""
        with self._lock:
            good = self._good.get(shading, self.initial)
            self._mark(program_key(good, shading, num_lights), error)
            history = self._history.get(shading)
            if history:
                self._good[shading] = history.pop()

    def _mark(self, key: tuple, error: dict) -> None:
        self._overran.pop(key, None)
        self._overran[key] = error
        for old in list(self._overran)[:-OVERRAN_KEPT]:
            del self._overran[old]

    def write(self, sources: dict[str, str]) -> None:
        """Put `sources` on disk (only the files whose text changed)."""
        with self._lock:
            for name, text in sources.items():
                if self._on_disk.get(name) != text:
                    (self.folder / name).write_text(text, encoding="utf-8")
                    self._on_disk[name] = text

    def restore(self, shading: str) -> None:
        """Put mode `shading`'s last good set back on disk."""
        self.write(self.good(shading))
