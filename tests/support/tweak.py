"""A client of the tweak page's WebSocket protocol, and its JPEG frames decoded. The client
connects with websockets (the tweak extra), imported when one is made: the modules that use it
skip first where that extra is missing."""

from __future__ import annotations

import io
import json
import time

import numpy as np

from glphong.tweak.protocol import unpack_frame


class Page:
    """A WebSocket client speaking the page's protocol, with bounded waits."""

    def __init__(self, server, **kw):
        from websockets.sync import client as websockets_sync

        self._connection = websockets_sync.connect(
            f"ws://127.0.0.1:{server.port}/ws?token={server.token}", max_size=None, open_timeout=10, **kw
        )
        self.ws = self._connection.__enter__()
        self.seq = 0
        self.init = self.expect("init")

    def close(self):
        self._connection.__exit__(None, None, None)

    def send(self, **msg):
        self.seq += 1
        msg.setdefault("seq", self.seq)
        self.ws.send(json.dumps(msg))
        return msg["seq"]

    def send_raw(self, data):
        self.ws.send(data)

    def recv(self, timeout=15.0):
        data = self.ws.recv(timeout=timeout)
        if isinstance(data, bytes):
            header, image = unpack_frame(data)
            return header, image
        return json.loads(data), None

    def expect(self, kind, timeout=15.0, seq=None):
        """The next message of `kind` (and `seq`, if given); others before it are skipped."""
        deadline = time.monotonic() + timeout
        seen = []
        while True:
            left = deadline - time.monotonic()
            if left <= 0:
                raise AssertionError(f"no {kind!r} message (seq {seq}) within {timeout} s; saw {seen}")
            try:
                msg, payload = self.recv(timeout=left)
            except TimeoutError:
                raise AssertionError(
                    f"no {kind!r} message (seq {seq}) within {timeout} s; saw {seen}"
                ) from None
            seen.append((msg.get("type"), msg.get("seq")))
            if msg.get("type") == kind and (seq is None or msg.get("seq") == seq):
                return (msg, payload) if kind == "frame" else msg

    def frame(self, seq=None, timeout=15.0):
        header, data = self.expect("frame", timeout, seq)
        return header, decode(data)

    def quiet_until_pong(self):
        """Messages that arrive before the reply to a ping sent now."""
        seq = self.send(type="ping")
        got = []
        while True:
            msg, _ = self.recv()
            if msg.get("type") == "pong" and msg.get("seq") == seq:
                return got
            got.append(msg)


def decode(data: bytes) -> np.ndarray:
    from PIL import Image

    return np.asarray(Image.open(io.BytesIO(data)).convert("RGB"), dtype=np.float32) / 255
