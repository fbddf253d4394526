"""viser's websocket wire format as a client speaks it, for clients without a browser:
the security tests' raw tabs and the load benchmark's clients.

A frame from the server is an 8-byte uncompressed size, an 8-byte compressed size and
a zstd-compressed msgpack map whose ``messages`` are the messages; a client sends one
msgpack message per frame. A tab counts as connected from its first camera message.
(msgspec and zstandard are viser's own dependencies.)
"""

from __future__ import annotations

from typing import Any

import msgspec
import viser
import zstandard

SUBPROTOCOL = f"viser-v{viser.__version__}"

# What a browser tab sends first: viser registers the client on it.
REGISTER_CAMERA: dict[str, Any] = {
    "type": "ViewerCameraMessage",
    "wxyz": [1.0, 0.0, 0.0, 0.0],
    "position": [0.0, -0.5, 0.3],
    "fov": 1.0,
    "near": 0.01,
    "far": 100.0,
    "image_height": 480,
    "image_width": 640,
    "look_at": [0.0, 0.0, 0.0],
    "up_direction": [0.0, 0.0, 1.0],
}


def decode_frame(frame: bytes) -> list[dict[str, Any]]:
    """The messages of one frame the server sent."""
    compressed_size = int.from_bytes(frame[8:16], "little")
    inner = zstandard.ZstdDecompressor().decompress(
        frame[16 : 16 + compressed_size], max_output_size=int.from_bytes(frame[0:8], "little")
    )
    return list(msgspec.msgpack.decode(inner)["messages"])


def encode_message(message: dict[str, Any]) -> bytes:
    """One frame a client sends."""
    return msgspec.msgpack.encode(message)
