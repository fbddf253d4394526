"""The time-stamped 61-byte framing of the CyberGlove, as the ``cyberglove`` driver on
PyPI (0.2.9) speaks it -- ``?protocol=timestamped`` of the serial and Wi-Fi sources.

What that driver does (our code is written from this description, not copied)::

    host -> glove   "1E4010111" NUL      (configure), then
                    "1S" NUL             (start streaming)
                    ^C (0x03)            (stop, when closing)
    glove -> host   61-byte packets, back to back, no reply to the commands:
                    14 bytes  ASCII time stamp matching  ..:..:..:..:.S
                    44 bytes  22 sensor values, big-endian uint16
                     3 bytes  trailer (not interpreted)

The driver finds packet boundaries by that time-stamp pattern and resynchronises on it.
It does not decode the time stamp or the trailer, and neither do we: a sample is
stamped on arrival. Values are normalised by ``full_scale`` (4095 by default: the
CyberGlove III's 12-bit readings in 16-bit words, the range our own 16-bit mode
reads); a value above it is dropped as out of range. A glove whose packets arrive but
all read above ``full_scale`` (one sending full 16-bit values) is told apart from one
that sends nothing, and the message suggests ``full_scale=65535``. The driver streams
22 sensors only.
"""

from __future__ import annotations

import contextlib
import re
import threading
import time
from typing import TYPE_CHECKING

import numpy as np

from app.streams.base import Sample, StreamUnavailableError
from app.streams.cyberglove import protocol as p
from app.streams.drops import DropReason
from synergies.glove import glove_layout

if TYPE_CHECKING:
    from app.streams.base import QueueSource
    from app.streams.cyberglove.link import GloveOptions, Transport

CONFIGURE = b"1E4010111\x00"
START = b"1S\x00"
STOP = p.STOP
STAMP_LEN = 14
N_SENSORS = 22
TRAILER_LEN = 3
PACKET_LEN = STAMP_LEN + 2 * N_SENSORS + TRAILER_LEN  # 61
# The driver's pattern, with re's default meaning of "." (any byte but a newline).
STAMP = re.compile(rb"..:..:..:..:.S")
DEFAULT_FULL_SCALE = 4095
FIRST_PACKET_TIMEOUT_S = 1.0
READ_CHUNK = 4096


class TimestampedParser:
    """Feed bytes as they arrive; get (values, None) or drop reasons back, never an exception.

    A packet starts at a time stamp. Bytes before one are garbage; a packet in which a
    new time stamp starts before its end lost bytes (truncated) and is skipped up to
    that stamp.
    """

    MAX_BUFFER = 1 << 16

    def __init__(self, full_scale: int = DEFAULT_FULL_SCALE) -> None:
        self.full_scale = full_scale
        self._buf = bytearray()
        self.out_of_range = 0  # packets dropped for a value above full_scale ...
        self.largest_value = 0  # ... and the largest value they held

    def pending(self) -> int:
        return len(self._buf)

    def feed(self, data: bytes) -> list[np.ndarray | DropReason]:
        out: list[np.ndarray | DropReason] = []
        buf = self._buf
        buf += data
        if len(buf) > self.MAX_BUFFER:  # a flood with no time stamp in it
            del buf[: len(buf) - PACKET_LEN]
            out.append(DropReason.GARBAGE)
        while len(buf) >= STAMP_LEN:
            found = STAMP.search(buf)
            if found is None:
                del buf[: len(buf) - (STAMP_LEN - 1)]  # keep what may start a stamp
                out.append(DropReason.GARBAGE)
                break
            if found.start() > 0:
                del buf[: found.start()]
                out.append(DropReason.GARBAGE)
            if len(buf) < PACKET_LEN:
                break
            cut = STAMP.search(buf, 1, PACKET_LEN)
            if cut is not None:  # the next packet began inside this one
                del buf[: cut.start()]
                out.append(DropReason.TRUNCATED)
                continue
            packet = bytes(buf[:PACKET_LEN])
            del buf[:PACKET_LEN]
            out.append(self.decode(packet))
        return out

    def decode(self, packet: bytes) -> np.ndarray | DropReason:
        raw = np.frombuffer(packet, dtype=">u2", count=N_SENSORS, offset=STAMP_LEN)
        largest = int(raw.max())
        if largest > self.full_scale:
            self.out_of_range += 1
            self.largest_value = max(self.largest_value, largest)
            return DropReason.OUT_OF_RANGE
        return raw.astype(np.float64) / float(self.full_scale)


def out_of_range_hint(parser: TimestampedParser) -> str:
    """What to say when packets arrive but read above ``full_scale``."""
    n = parser.out_of_range
    return (
        f"{n} time-stamped packet{'s' if n != 1 else ''} arrived with values above "
        f"full_scale={parser.full_scale} (up to {parser.largest_value}), dropped as "
        "out_of_range; a glove that sends full 16-bit values needs full_scale=65535 "
        "(e.g. ?protocol=timestamped&full_scale=65535)"
    )


def encode_packet(counts: np.ndarray, stamp: bytes = b"00:00:00:00:0S") -> bytes:
    """A packet from 22 integer counts (what a glove of this framing sends)."""
    if not STAMP.fullmatch(stamp):
        raise ValueError(f"time stamp {stamp!r} does not match {STAMP.pattern!r}")
    body = np.asarray(counts, dtype=np.int64).astype(">u2").tobytes()
    return stamp + body + b"\x00" * TRAILER_LEN


class TimestampedSession:
    """The session of a glove speaking this framing, with ``GloveSession``'s interface."""

    def __init__(self, transport: Transport, options: GloveOptions) -> None:
        self.transport = transport
        self.options = options
        self.fmt: p.FrameFormat | None = None
        self._parser = TimestampedParser(options.full_scale)
        self._early: list[np.ndarray | DropReason] = []
        self._host_t = 0.0
        self._hinted = False  # the out-of-range hint was put in the source's status

    def handshake(self) -> p.FrameFormat:
        """Stop a stream left running, configure, start, and wait for a first packet."""
        self.transport.write(STOP)
        deadline = time.perf_counter() + 0.5
        while time.perf_counter() < deadline and self.transport.read(READ_CHUNK, 0.05):
            pass  # a stream left running, until the line goes quiet
        self.transport.write(CONFIGURE)
        self.transport.write(START)
        deadline = time.perf_counter() + FIRST_PACKET_TIMEOUT_S
        while not any(isinstance(item, np.ndarray) for item in self._early):
            left = deadline - time.perf_counter()
            if left <= 0:
                # Packets that arrived but read out of range are not "no packet".
                if self._parser.out_of_range:
                    raise StreamUnavailableError(
                        f"no usable packet from the CyberGlove within "
                        f"{FIRST_PACKET_TIMEOUT_S:g} s of '1S': {out_of_range_hint(self._parser)}"
                    )
                raise StreamUnavailableError(
                    "no time-stamped packet from the CyberGlove within "
                    f"{FIRST_PACKET_TIMEOUT_S:g} s of '1S' (protocol=timestamped)"
                )
            data = self.transport.read(READ_CHUNK, min(left, 0.05))
            if data:
                self._early += self._parser.feed(data)
        # What came before the first packet is start-up noise, not a bad sample.
        first = next(i for i, item in enumerate(self._early) if isinstance(item, np.ndarray))
        self._early = self._early[first:]
        self.fmt = p.FrameFormat(N_SENSORS, sixteen_bit=True)
        return self.fmt

    def _emit_all(self, items: list[np.ndarray | DropReason], source: QueueSource) -> None:
        now = time.perf_counter()
        names = glove_layout(N_SENSORS)
        for item in items:
            if isinstance(item, DropReason):
                source._drop(item)
                if item is DropReason.OUT_OF_RANGE and not self._hinted:
                    # Some packets were in range (the handshake passed), most may not be.
                    self._hinted = True
                    source._set_status(f"connected, but {out_of_range_hint(self._parser)}")
                continue
            # Stamped on arrival, strictly ordered (one read may hold several packets).
            t = self._host_t = max(now, self._host_t + 1e-6)
            source._emit(Sample(t, item, names, "raw", now, None))

    def run(self, source: QueueSource, stop: threading.Event) -> None:
        """Read packets until ``stop`` is set; transport errors propagate."""
        if self.fmt is None:
            self.handshake()
        self._emit_all(self._early, source)
        self._early = []
        try:
            while not stop.is_set():
                data = self.transport.read(READ_CHUNK, 0.05)
                if data:
                    self._emit_all(self._parser.feed(data), source)
        finally:
            with contextlib.suppress(OSError):
                self.transport.write(STOP)
