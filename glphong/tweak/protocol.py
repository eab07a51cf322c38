"""The messages between the tweak page and the server, validated at the boundary.

Page to server (JSON text, one object per message; ``seq`` is an optional counter the page
uses to match frames to its own changes):

    {"type": "set", "seq": 7, "ka": 0.2, "lights": [{"type": "point", "position": [x, y, z],
     "intensity": [r, g, b], "shadow": false}], "camera": {"eye": [...], "target": [...],
     "up": [...]}, "uniforms": {"u_warp": 0.3}, ...}     any subset of the fields of `SET_FIELDS`
    {"type": "source", "seq": 8, "file": "phong.frag", "text": "#version 330 core ..."}
    {"type": "new_mode", "seq": 10, "name": "toon", "from": "phong"}   a copy of a mode
    {"type": "ping", "seq": 9}

``set`` also takes ``playing`` (u_time runs), ``time`` (u_time's value now, seconds) and
``mouse`` (u_mouse, pixels from the bottom left of the image). ``object`` (an index into the
scene's objects, as the ``init`` message lists them) selects the object whose material the
sliders show; ``ka``, ``kd``, ``ks``, ``shininess``, ``color``, ``emissive``, ``opacity``,
``alpha_mode`` and ``alpha_cutoff`` in the same message apply to that object's material only
(without ``object``: to the selected one).

``lights`` is the whole list of lights. Each has a ``type``: "point" (the default; a
``position``), "spot" (a ``position``, a ``direction`` and its cone's half-angles
``inner_cone`` < ``outer_cone``, degrees in [0, 90]) or "directional" (a ``direction``); and
``intensity``, ``shadow`` (true: objects cast shadows from it) and, for point and spot lights,
``attenuation`` and ``range`` (null: unbounded), which the page sends back as it got them.

Server to page: JSON text (``init``, ``compiled``, ``shader_error``, ``error``, ``pong``; and
what another page changed: ``state``, ``source``, ``modes``) and
binary frames: a 4-byte big-endian header length, the header as UTF-8 JSON
(``{"type": "frame", "seq": ..., "format": "jpeg", ...}``), then the encoded image.
"""

from __future__ import annotations

import json
import math
import re
import struct
from collections.abc import Sequence
from typing import Any

from ..errors import GlphongError
from ..material import ALPHA_MODES
from ..renderer import BUILTIN_UNIFORMS

#: The largest shader source the page may send (UTF-8 bytes).
MAX_SOURCE_BYTES = 256 * 1024
#: The largest message: one source plus room for the JSON around it.
MAX_MESSAGE_BYTES = MAX_SOURCE_BYTES + 16 * 1024
#: Lights the page may ask for (the GL context may allow fewer; the session checks).
MAX_LIGHTS = 16
#: Custom uniforms set at once.
MAX_UNIFORMS = 64
#: The largest object index a message may name (the session checks it against its scene).
MAX_OBJECTS = 65536

# Uniforms the renderer sets itself (`glphong.renderer.BUILTIN_UNIFORMS`): the page's own sliders
# drive them, not the uniform panel.
#: Uniforms the session sets on every frame, as glslViewer and Shadertoy do: seconds,
#: the image size in pixels, the mouse in pixels from the bottom left.
FRAME_UNIFORMS = ("u_time", "u_resolution", "u_mouse")
#: Shading modes a session may hold (the starting ones and the page's copies).
MAX_MODES = 32
#: The material fields of a ``set`` message: they apply to the selected object's material.
MATERIAL_FIELDS = (
    "ka",
    "kd",
    "ks",
    "shininess",
    "color",
    "emissive",
    "opacity",
    "alpha_mode",
    "alpha_cutoff",
)
SET_FIELDS = (
    "shading",
    "object",
    *MATERIAL_FIELDS,
    "ambient",
    "background",
    "lights",
    "camera",
    "uniforms",
    "playing",
    "time",
    "mouse",
)
MESSAGE_TYPES = ("set", "source", "new_mode", "ping")
#: Bounds of the material and light fields: wide enough for any scene, finite.
RANGES = {
    "ka": (0.0, 100.0),
    "kd": (0.0, 100.0),
    "ks": (0.0, 100.0),
    "shininess": (0.0, 100000.0),
    "opacity": (0.0, 1.0),
    "alpha_cutoff": (0.0, 1.0),
}
#: The kinds of light the page shows and their fields (beyond intensity and shadow).
LIGHT_KINDS = {
    "point": ("position", "attenuation", "range"),
    "spot": ("position", "direction", "inner_cone", "outer_cone", "attenuation", "range"),
    "directional": ("direction",),
}
_LIGHT_REQUIRED = {"point": ("position",), "spot": ("position", "direction"), "directional": ("direction",)}
MAX_COORDINATE = 1e12
_UNIFORM_NAME = re.compile(r"^[A-Za-z_][A-Za-z0-9_]{0,63}$")
_FILE_NAME = re.compile(r"^[A-Za-z0-9_][A-Za-z0-9_.-]{0,63}$")
_MODE_NAME = re.compile(r"^[A-Za-z_][A-Za-z0-9_]{0,31}$")


class ProtocolError(GlphongError, ValueError):
    """A message from the page is malformed; the reply names the field and what was wrong."""

    def __init__(self, message: str, seq: int | None = None):
        super().__init__(message)
        self.seq = seq


def _reject_constant(name: str):
    raise ValueError(f"{name} is not a number JSON allows")


def parse_message(raw: Any) -> dict[str, Any]:
    """Decode and validate one message from the page: a normalised dict (numbers as floats,
    vectors as 3-tuples), or `ProtocolError`."""
    if isinstance(raw, (bytes, bytearray)):
        raise ProtocolError("expected a JSON text message, got a binary one")
    if not isinstance(raw, str):
        raise ProtocolError(f"expected a JSON text message, got {type(raw).__name__}")
    if len(raw) > MAX_MESSAGE_BYTES or len(raw.encode("utf-8", "surrogatepass")) > MAX_MESSAGE_BYTES:
        raise ProtocolError(
            f"message too large: {len(raw.encode('utf-8', 'surrogatepass'))} bytes, "
            f"the limit is {MAX_MESSAGE_BYTES} (a shader source may have at most "
            f"{MAX_SOURCE_BYTES} bytes)"
        )
    try:
        msg = json.loads(raw, parse_constant=_reject_constant)
    except (ValueError, RecursionError) as exc:
        raise ProtocolError(f"not valid JSON: {exc}") from None
    if not isinstance(msg, dict):
        raise ProtocolError(f'expected a JSON object with a "type", got a JSON {_json_kind(msg)}')
    seq = msg.get("seq")
    if seq is not None and (not _is_int(seq) or not 0 <= seq < 2**53):
        raise ProtocolError(f"seq: expected a whole number from 0 to 2**53 - 1, got {_show(seq)}")
    kind = msg.get("type")
    if kind not in MESSAGE_TYPES:
        raise ProtocolError(
            f"type: expected one of {', '.join(map(repr, MESSAGE_TYPES))}, got {_show(kind)}", seq
        )
    try:
        return _VALIDATORS[kind](msg)
    except ProtocolError as exc:
        exc.seq = seq
        raise


def _validate_set(msg: dict) -> dict:
    _only(msg, ("type", "seq") + SET_FIELDS)
    out: dict[str, Any] = {"type": "set", "seq": msg.get("seq")}
    for name in ("ka", "kd", "ks", "shininess", "opacity", "alpha_cutoff"):
        if name in msg:
            lo, hi = RANGES[name]
            out[name] = number(name, msg[name], lo, hi)
    if "alpha_mode" in msg:
        if msg["alpha_mode"] not in ALPHA_MODES:
            modes = ", ".join(map(repr, ALPHA_MODES))
            raise ProtocolError(f"alpha_mode: expected one of {modes}, got {_show(msg['alpha_mode'])}")
        out["alpha_mode"] = msg["alpha_mode"]
    if "object" in msg:
        value = msg["object"]
        if not _is_int(value) or not 0 <= value < MAX_OBJECTS:
            raise ProtocolError(
                f"object: expected the index of an object, a whole number from 0 to "
                f"{MAX_OBJECTS - 1}, got {_show(value)}"
            )
        out["object"] = value
    if "color" in msg:
        out["color"] = vector("color", msg["color"], 0.0, 1.0)
    if "emissive" in msg:
        out["emissive"] = vector("emissive", msg["emissive"], 0.0, 1.0)
    if "shading" in msg:
        value = msg["shading"]
        if not isinstance(value, str) or not 0 < len(value) <= 64:
            raise ProtocolError(f"shading: expected a shading mode name, got {_show(value)}")
        out["shading"] = value
    if "ambient" in msg:
        out["ambient"] = vector("ambient", msg["ambient"], 0.0, 100.0)
    if "background" in msg:
        out["background"] = vector("background", msg["background"], 0.0, 1.0)
    if "lights" in msg:
        out["lights"] = lights(msg["lights"])
    if "camera" in msg:
        out["camera"] = camera(msg["camera"])
    if "uniforms" in msg:
        out["uniforms"] = uniforms(msg["uniforms"])
    if "playing" in msg:
        if not isinstance(msg["playing"], bool):
            raise ProtocolError(f"playing: expected true or false, got {_show(msg['playing'])}")
        out["playing"] = msg["playing"]
    if "time" in msg:
        out["time"] = number("time", msg["time"], 0.0, 1e9)
    if "mouse" in msg:
        value = msg["mouse"]
        if not isinstance(value, list) or len(value) != 2:
            raise ProtocolError(f"mouse: expected a list of 2 numbers (pixels), got {_show(value)}")
        out["mouse"] = tuple(number(f"mouse[{i}]", v, -1e6, 1e6) for i, v in enumerate(value))
    return out


def _validate_new_mode(msg: dict) -> dict:
    _only(msg, ("type", "seq", "name", "from"))
    name, source = msg.get("name"), msg.get("from")
    if not isinstance(name, str) or not _MODE_NAME.match(name):
        raise ProtocolError(
            f"name: expected a mode name (a letter or _, then letters, digits or _; "
            f"at most 32), got {_show(name)}"
        )
    if not isinstance(source, str) or not _MODE_NAME.match(source):
        raise ProtocolError(f"from: expected the name of the mode to copy, got {_show(source)}")
    return {"type": "new_mode", "seq": msg.get("seq"), "name": name, "from": source}


def check_new_mode(name: str, source: str, shadings: Sequence[str], seq) -> None:
    """A validated new_mode message's copy of mode `source` named `name`, against the
    session's `shadings`: the source one of them, the name new, at most MAX_MODES in all."""
    if source not in shadings:
        raise ProtocolError(f"from: expected one of {', '.join(map(repr, shadings))}, got {source!r}", seq)
    if name in shadings:
        raise ProtocolError(f"name: there is already a mode {name!r}", seq)
    if len(shadings) >= MAX_MODES:
        raise ProtocolError(f"name: the page holds at most {MAX_MODES} modes", seq)


def _validate_source(msg: dict) -> dict:
    _only(msg, ("type", "seq", "file", "text"))
    name = msg.get("file")
    if not isinstance(name, str) or not _FILE_NAME.match(name):
        raise ProtocolError(f'file: expected a shader file name such as "phong.frag", got {_show(name)}')
    text = msg.get("text")
    if not isinstance(text, str):
        raise ProtocolError(f"text: expected the shader source as a string, got {_show(text)}")
    size = len(text.encode("utf-8", "surrogatepass"))
    if size > MAX_SOURCE_BYTES:
        raise ProtocolError(f"text: the source of {name} has {size} bytes, the limit is {MAX_SOURCE_BYTES}")
    if "\x00" in text:
        raise ProtocolError(f"text: the source of {name} contains a NUL character")
    try:
        text.encode("utf-8")
    except UnicodeEncodeError:
        raise ProtocolError(f"text: the source of {name} is not valid Unicode") from None
    return {"type": "source", "seq": msg.get("seq"), "file": name, "text": text}


def _validate_ping(msg: dict) -> dict:
    _only(msg, ("type", "seq"))
    return {"type": "ping", "seq": msg.get("seq")}


_VALIDATORS = {
    "set": _validate_set,
    "source": _validate_source,
    "new_mode": _validate_new_mode,
    "ping": _validate_ping,
}


# -- field validators ------------------------------------------------------------------------------


def number(name: str, value: Any, lo: float = -MAX_COORDINATE, hi: float = MAX_COORDINATE) -> float:
    if not _is_number(value) or not math.isfinite(value) or not lo <= value <= hi:
        raise ProtocolError(f"{name}: expected a number in [{lo:g}, {hi:g}], got {_show(value)}")
    return float(value)


def vector(name: str, value: Any, lo: float = -MAX_COORDINATE, hi: float = MAX_COORDINATE) -> tuple:
    if not isinstance(value, list) or len(value) != 3:
        raise ProtocolError(f"{name}: expected a list of 3 numbers in [{lo:g}, {hi:g}], got {_show(value)}")
    return tuple(number(f"{name}[{i}]", v, lo, hi) for i, v in enumerate(value))


def lights(value: Any) -> list[dict]:
    if not isinstance(value, list) or len(value) > MAX_LIGHTS:
        raise ProtocolError(
            f"lights: expected a list of at most {MAX_LIGHTS} lights "
            f'{{"type": "point", "position": [x, y, z], "intensity": [r, g, b]}}, got {_show(value)}'
        )
    return [light(f"lights[{i}]", x) for i, x in enumerate(value)]


def light(where: str, value: Any) -> dict:
    """One light of a ``lights`` list (`LIGHT_KINDS`), its fields checked for its kind."""
    if not isinstance(value, dict):
        raise ProtocolError(
            f"{where}: expected an object with a type, position and intensity, got {_show(value)}"
        )
    kind = value.get("type", "point")
    if kind not in LIGHT_KINDS:
        raise ProtocolError(
            f"{where}.type: expected one of {', '.join(map(repr, LIGHT_KINDS))}, got {_show(kind)}"
        )
    fields = LIGHT_KINDS[kind]
    extra = [k for k in value if k not in ("type", "intensity", "shadow") + fields]
    if extra:
        raise ProtocolError(
            f"{where}: unknown field {_show(extra[0])} for a {kind} light; expected "
            f"{', '.join(('type', 'intensity', 'shadow') + fields)}"
        )
    for name in _LIGHT_REQUIRED[kind]:
        if name not in value:
            raise ProtocolError(f'{where}: missing "{name}" (a {kind} light has one)')
    out: dict[str, Any] = {
        "type": kind,
        "intensity": vector(f"{where}.intensity", value.get("intensity", [1, 1, 1]), 0.0, 1000.0),
    }
    shadow = value.get("shadow", False)
    if not isinstance(shadow, bool):
        raise ProtocolError(f"{where}.shadow: expected true or false, got {_show(shadow)}")
    out["shadow"] = shadow
    if "position" in fields:
        out["position"] = vector(f"{where}.position", value["position"])
    if "direction" in fields:
        d = vector(f"{where}.direction", value["direction"])
        if not any(d):
            raise ProtocolError(f"{where}.direction: expected a non-zero vector, got [0, 0, 0]")
        out["direction"] = d
    if kind == "spot":
        inner = number(f"{where}.inner_cone", value.get("inner_cone", 0.0), 0.0, 90.0)
        outer = number(f"{where}.outer_cone", value.get("outer_cone", 45.0), 0.0, 90.0)
        if not inner < outer:
            raise ProtocolError(
                f"{where}.inner_cone: expected less than outer_cone ({outer:g} degrees), got {inner:g}"
            )
        out["inner_cone"], out["outer_cone"] = inner, outer
    if "attenuation" in value:
        att = vector(f"{where}.attenuation", value["attenuation"], 0.0, MAX_COORDINATE)
        if not any(att):
            raise ProtocolError(f"{where}.attenuation: expected (c, l, q) >= 0, not all 0, got [0, 0, 0]")
        out["attenuation"] = att
    if value.get("range") is not None:
        out["range"] = number(f"{where}.range", value["range"], 0.0, MAX_COORDINATE)
        if out["range"] == 0:
            raise ProtocolError(f"{where}.range: expected a distance above 0 or null, got 0")
    return out


def camera(value: Any) -> dict:
    if not isinstance(value, dict):
        raise ProtocolError(f"camera: expected an object with eye, target and up, got {_show(value)}")
    _only(value, ("eye", "target", "up"), where="camera")
    missing = [k for k in ("eye", "target", "up") if k not in value]
    if missing:
        raise ProtocolError(f"camera: missing {', '.join(missing)}")
    return {k: vector(f"camera.{k}", value[k]) for k in ("eye", "target", "up")}


def uniforms(value: Any) -> dict:
    if not isinstance(value, dict) or len(value) > MAX_UNIFORMS:
        raise ProtocolError(
            f"uniforms: expected an object of at most {MAX_UNIFORMS} name: value pairs, got {_show(value)}"
        )
    out: dict[str, Any] = {}
    for name, v in value.items():
        if not _UNIFORM_NAME.match(name):
            raise ProtocolError(f"uniforms: {_show(name)} is not a GLSL identifier")
        if name in BUILTIN_UNIFORMS or name in FRAME_UNIFORMS:
            raise ProtocolError(f"uniforms.{name}: a built-in uniform; set it with its own field")
        if isinstance(v, bool):
            out[name] = v
        elif _is_number(v):
            out[name] = number(f"uniforms.{name}", v)
        elif isinstance(v, list):
            out[name] = vector(f"uniforms.{name}", v)
        else:
            raise ProtocolError(f"uniforms.{name}: expected a number, a boolean or 3 numbers, got {_show(v)}")
    return out


# -- frames ------------------------------------------------------------------------------------------


def pack_frame(header: dict, image: bytes) -> bytes:
    """A binary frame message: header length (4 bytes, big-endian), JSON header, image."""
    head = json.dumps(header, separators=(",", ":")).encode("utf-8")
    return struct.pack(">I", len(head)) + head + image


def unpack_frame(data: bytes) -> tuple:
    """(header, image bytes) of a `pack_frame` message."""
    (n,) = struct.unpack(">I", data[:4])
    return json.loads(data[4 : 4 + n].decode("utf-8")), data[4 + n :]


# -- helpers -----------------------------------------------------------------------------------------


def _only(msg: dict, allowed: tuple, where: str | None = None) -> None:
    extra = [k for k in msg if k not in allowed]
    if extra:
        what = where or f"a {msg.get('type')!r} message"
        fields = ", ".join(a for a in allowed if a not in ("type", "seq"))
        raise ProtocolError(f"unknown field {_show(extra[0])} in {what}; expected {fields or 'none'}")


def _is_int(value: Any) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


def _is_number(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def _json_kind(value: Any) -> str:
    return {list: "array", str: "string", bool: "boolean", type(None): "null"}.get(type(value), "number")


def _show(value: Any) -> str:
    text = json.dumps(value) if not isinstance(value, float) or math.isfinite(value) else repr(value)
    return text if len(text) <= 60 else text[:57] + "..."
