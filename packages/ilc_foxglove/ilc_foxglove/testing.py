"""A Foxglove WebSocket client for tests: connects to a live server, subscribes to every channel
it advertises and keeps what arrives, decoded with the advertised schemas.

Uses the ``websockets`` package with the subprotocol ``foxglove.sdk.v1`` (what Foxglove
speaks), not the server's own code. :class:`ClientThread` runs it beside the nodes;
:func:`protobuf_class` decodes the SDK's protobuf channels (``foxglove.FrameTransforms`` on
``/tf``), :func:`link_transforms` turns their transforms into the project's LinkTransform.
"""

from __future__ import annotations

import asyncio
import base64
import json
import struct
import threading
import time

import numpy as np
import websockets
from google.protobuf import descriptor_pb2, descriptor_pool, message_factory
from robot_path.link_frames import LinkTransform

SUBPROTOCOL = "foxglove.sdk.v1"
#: Opcode of a binary message-data frame.
MESSAGE_DATA = 0x01


def protobuf_class(channel: dict):
    """The message class of a protobuf channel, from its advertised FileDescriptorSet."""
    files = descriptor_pb2.FileDescriptorSet.FromString(base64.b64decode(channel["schema"]))
    pool = descriptor_pool.DescriptorPool()
    for f in files.file:
        pool.Add(f)
    return message_factory.GetMessageClass(pool.FindMessageTypeByName(channel["schemaName"]))


def link_transforms(msg) -> list[LinkTransform]:
    """The transforms of a decoded ``foxglove.FrameTransforms``."""
    out = []
    for t in msg.transforms:
        p, r = t.translation, t.rotation
        out.append(LinkTransform(t.parent_frame_id, t.child_frame_id,
                                 np.array([p.x, p.y, p.z]), np.array([r.x, r.y, r.z, r.w])))
    return out


def stamp_ns(msg) -> int:
    """The timestamp (ns) of the first transform of a decoded ``foxglove.FrameTransforms``."""
    ts = msg.transforms[0].timestamp
    return ts.seconds * 1_000_000_000 + ts.nanos


async def _connect(url: str, timeout: float):
    """Open ``url``, trying again until ``timeout`` s passed (a server still starting)."""
    end = time.monotonic() + timeout
    while True:
        try:
            return await websockets.connect(url, subprotocols=[SUBPROTOCOL], max_size=None)
        except OSError:
            if time.monotonic() > end:
                raise
            await asyncio.sleep(0.2)


async def collect(port: int, seconds: float, got: dict[str, list], channels: dict,
                  connect_timeout: float = 0.0, host: str = "127.0.0.1") -> None:
    """Subscribe to every channel advertised for ``seconds`` after connecting (or until the
    server closes); the payloads by topic as (log time ns, bytes) into ``got``, the channels by
    topic into ``channels``."""
    ws = await _connect(f"ws://{host}:{port}", connect_timeout)
    async with ws:
        by_sub: dict[int, str] = {}
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            try:
                msg = await asyncio.wait_for(ws.recv(), max(0.01, end - time.monotonic()))
            except (TimeoutError, websockets.ConnectionClosed):  # time is up, or server gone
                break
            if isinstance(msg, str):
                data = json.loads(msg)
                if data["op"] == "advertise":
                    subs = []
                    for ch in data["channels"]:
                        sub = len(by_sub) + 1
                        channels[ch["topic"]] = ch
                        by_sub[sub] = ch["topic"]
                        subs.append({"id": sub, "channelId": ch["id"]})
                    await ws.send(json.dumps({"op": "subscribe", "subscriptions": subs}))
                continue
            if msg[0] != MESSAGE_DATA:
                raise AssertionError(f"unexpected binary opcode {msg[0]}")
            sub, log_time = struct.unpack_from("<IQ", msg, 1)
            got.setdefault(by_sub[sub], []).append((log_time, bytes(msg[13:])))


class ClientThread(threading.Thread):
    """:func:`collect` on a thread of its own; after :meth:`join`, :attr:`got`,
    :attr:`channels` and :attr:`error` (what it raised, None)."""

    def __init__(self, port: int, seconds: float, connect_timeout: float = 0.0) -> None:
        super().__init__(daemon=True, name="foxglove-client")
        self.port, self.seconds, self.connect_timeout = port, seconds, connect_timeout
        self.got: dict[str, list] = {}
        self.channels: dict[str, dict] = {}
        self.error: BaseException | None = None

    def run(self) -> None:
        try:
            asyncio.run(collect(self.port, self.seconds, self.got, self.channels,
                                self.connect_timeout))
        except BaseException as exc:  # reported by the test
            self.error = exc
