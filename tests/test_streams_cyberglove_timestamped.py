"""The time-stamped 61-byte CyberGlove framing (``protocol=timestamped``), end to end over a
real pty and real loopback TCP, against a glove simulator written here from the framing's
description (app/streams/cyberglove/timestamped.py), not from the driver."""

from __future__ import annotations

import os
import re
import select
import socket
import threading
import tty

import numpy as np
import pytest
from glove_loop import WAIT, serve_glove, wait_for

from app.streams.base import StreamUnavailableError
from app.streams.cyberglove.protocol import TimestampUnwrapper
from app.streams.cyberglove.timestamped import PACKET_LEN, TimestampedParser, encode_packet
from app.streams.drops import DropReason
from app.streams.registry import open_source
from app.streams.spec import SourceSpecError, parse_source_spec
from synergies.glove import GLOVE_22

FULL_SCALE = 4095


class StampedGlove:
    """A glove of this framing: "1E4010111" NUL configures, "1S" NUL starts 61-byte
    packets at 100 Hz (time stamp, 22 big-endian uint16, 3 trailer bytes), ^C stops."""

    period = 0.01

    def __init__(self, send) -> None:
        self.send = send
        self.commands: list[bytes] = []
        self.streaming = False
        self.silent = False
        self.index = 0
        self._pending = b""
        self._lock = threading.Lock()

    @staticmethod
    def counts(j: int) -> list[int]:
        return [(97 * j + 131 * i) % (FULL_SCALE + 1) for i in range(22)]

    @staticmethod
    def stamp(j: int) -> bytes:
        centis = j % 100
        seconds = (j // 100) % 60
        return f"00:00:{seconds:02d}:{centis:02d}:{j % 10}S".encode()

    def packet(self, j: int) -> bytes:
        return encode_packet(self.counts(j), self.stamp(j))

    def inject(self, data: bytes) -> None:
        with self._lock:
            self.send(data)

    def feed(self, data: bytes) -> None:
        self._pending += data
        while self._pending:
            if self._pending[:1] == b"\x03":
                self.commands.append(b"\x03")
                self.streaming = False
                self._pending = self._pending[1:]
                continue
            end = self._pending.find(b"\x00")
            if end < 0:
                return
            command, self._pending = self._pending[: end + 1], self._pending[end + 1 :]
            self.commands.append(command)
            if command == b"1S\x00":
                self.streaming = True

    def tick(self) -> None:
        if self.streaming and not self.silent:
            with self._lock:
                self.send(self.packet(self.index))
                self.index += 1


class WideGlove(StampedGlove):
    """A glove of the same framing that uses the whole 16-bit word (0..65535)."""

    @staticmethod
    def counts(j: int) -> list[int]:
        return [4096 + (97 * j + 131 * i) % (65535 - 4096 + 1) for i in range(22)]


@pytest.fixture
def pty_glove(request):
    master, slave = os.openpty()
    tty.setraw(slave)
    kind = getattr(request, "param", StampedGlove)
    glove = kind(lambda data: os.write(master, data))
    stop = threading.Event()
    thread = threading.Thread(
        target=serve_glove,
        args=(
            glove,
            lambda t: bool(select.select([master], [], [], t)[0]),
            lambda: os.read(master, 4096),
            stop,
        ),
        daemon=True,
    )
    thread.start()
    yield glove, os.ttyname(slave)
    stop.set()
    thread.join(5)
    os.close(master)
    os.close(slave)


def sent_values(glove: StampedGlove) -> list[np.ndarray]:
    return [np.array(glove.counts(j)) / FULL_SCALE for j in range(glove.index + 1)]


def test_serial_timestamped_stream_end_to_end(pty_glove):
    glove, path = pty_glove
    with open_source(f"serial:{path}?protocol=timestamped") as source:
        assert wait_for(lambda: source.stats().received >= 50)
        samples = source.drain()
        # stop a stream left running, configure, start: in that order
        assert glove.commands[:3] == [b"\x03", b"1E4010111\x00", b"1S\x00"]
        assert samples[0].names == GLOVE_22 and samples[0].kind == "raw"
        sent = sent_values(glove)
        for sample in samples:  # every sample is exactly one packet the glove sent
            assert any(np.array_equal(sample.values, v) for v in sent)
        assert all(b.t > a.t for a, b in zip(samples, samples[1:], strict=False))
        assert source.stats().dropped == {}
    assert wait_for(lambda: glove.commands[-1] == b"\x03")  # streaming stopped on close


def test_noise_and_a_cut_packet_are_counted_and_the_stream_resynchronises(pty_glove):
    glove, path = pty_glove
    with open_source(f"serial:{path}?protocol=timestamped") as source:
        assert wait_for(lambda: source.stats().received >= 10)
        glove.inject(b"\xfe\xfd noise 12:3")  # noise, ending in a stamp's beginning
        glove.inject(glove.packet(10_000)[:30])  # a packet that lost its tail
        glove.inject(encode_packet([FULL_SCALE + 1] + [7] * 21))  # a value beyond full scale
        assert wait_for(
            lambda: {"garbage", "truncated", "out_of_range"} <= set(source.stats().dropped)
        )
        before = source.stats().received
        assert wait_for(lambda: source.stats().received >= before + 20)  # still streaming
        sent = sent_values(glove)
        for sample in source.drain():  # nothing misaligned got through
            assert any(np.array_equal(sample.values, v) for v in sent)


def test_a_glove_that_sends_nothing_is_a_runtime_error(tmp_path):
    master, slave = os.openpty()
    tty.setraw(slave)
    try:
        with pytest.raises(StreamUnavailableError, match="no time-stamped packet"):
            open_source(f"serial:{os.ttyname(slave)}?protocol=timestamped")
    finally:
        os.close(master)
        os.close(slave)


@pytest.mark.parametrize("pty_glove", [WideGlove], indirect=True)
def test_a_glove_sending_full_16_bit_values_is_told_to_use_full_scale_65535(pty_glove, capsys):
    from app.cli import main

    glove, path = pty_glove
    with pytest.raises(StreamUnavailableError) as err:
        open_source(f"serial:{path}?protocol=timestamped")
    message = str(err.value)
    assert glove.index > 0  # packets did arrive ...
    assert "no time-stamped packet" not in message  # ... so that is not what we say
    assert "values above full_scale=4095 (up to " in message and "out_of_range" in message
    assert "full_scale=65535" in message and "\n" not in message
    # The command line: one line, exit 1 (the device, not the command, is at odds).
    assert main(["project", "--source", f"serial:{path}?protocol=timestamped"]) == 1
    out, stderr = capsys.readouterr()
    assert out == "" and stderr.count("\n") == 1 and "full_scale=65535" in stderr
    # With the option the same glove streams, every value read on the whole word.
    with open_source(f"serial:{path}?protocol=timestamped&full_scale=65535") as source:
        assert wait_for(lambda: source.stats().received >= 20)
        sent = [np.array(glove.counts(j)) / 65535 for j in range(glove.index + 1)]
        for sample in source.drain():
            assert any(np.array_equal(sample.values, v) for v in sent)
        assert source.stats().dropped == {}


def test_out_of_range_packets_after_a_good_start_are_named_in_the_status(pty_glove):
    glove, path = pty_glove
    with open_source(f"serial:{path}?protocol=timestamped") as source:
        assert wait_for(lambda: source.stats().received >= 5)
        assert "out_of_range" not in source.stats().status
        glove.inject(encode_packet([65535] + [7] * 21))
        assert wait_for(lambda: "full_scale=65535" in source.stats().status)
        assert source.stats().dropped == {"out_of_range": 1}


def test_wifi_glove_speaking_the_timestamped_framing():
    with open_source("cyberglove-wifi:127.0.0.1:0?protocol=timestamped") as source:
        sock = socket.create_connection(("127.0.0.1", source.address[1]), timeout=WAIT)
        sock.sendall(b"o")
        glove = StampedGlove(sock.sendall)
        stop = threading.Event()
        thread = threading.Thread(
            target=serve_glove,
            args=(
                glove,
                lambda t: bool(select.select([sock], [], [], t)[0]),
                lambda: sock.recv(4096),
                stop,
            ),
            daemon=True,
        )
        thread.start()
        try:
            assert wait_for(lambda: source.stats().received >= 20)
            sample = source.drain()[0]
            assert any(np.array_equal(sample.values, v) for v in sent_values(glove))
            assert b"1S\x00" in glove.commands
        finally:
            stop.set()
            thread.join(5)
            sock.close()


def test_the_parser_finds_the_same_packets_however_the_bytes_arrive():
    rng = np.random.default_rng(4)
    glove = StampedGlove(lambda _: None)
    stream = b"".join(glove.packet(j) for j in range(40))
    expected = [np.array(glove.counts(j)) / FULL_SCALE for j in range(40)]
    for _ in range(30):
        parser = TimestampedParser()
        cuts = np.sort(rng.integers(0, len(stream), 12))
        got = []
        for chunk in np.split(np.frombuffer(stream, dtype=np.uint8), cuts):
            got += parser.feed(chunk.tobytes())
        assert len(got) == 40 and all(
            np.array_equal(a, b) for a, b in zip(got, expected, strict=True)
        )


def test_the_stamp_pattern_is_the_driver_s():
    assert len(encode_packet([0] * 22)) == PACKET_LEN == 61
    assert re.fullmatch(rb"..:..:..:..:.S", StampedGlove.stamp(123))
    with pytest.raises(ValueError, match="does not match"):
        encode_packet([0] * 22, b"00-00-00-00-0S")
    assert TimestampedParser().feed(b"x" * 100) == [DropReason.GARBAGE]


@pytest.mark.parametrize(
    ("spec", "message"),
    [
        ("serial:/dev/ttyUSB0?protocol=timestamped&mode=poll", "mode of serial does not apply"),
        ("serial:/dev/ttyUSB0?protocol=timestamped&bits=16", "bits of serial does not apply"),
        ("serial:/dev/ttyUSB0?full_scale=1000", "needs protocol=timestamped"),
        ("serial:/dev/ttyUSB0?protocol=ascii", "protocol='ascii'"),
    ],
)
def test_options_that_do_not_fit_the_protocol_are_refused(spec, message):
    from app.streams.sources.glove_options import glove_options

    with pytest.raises(SourceSpecError, match=message):
        glove_options(parse_source_spec(spec))


def test_timestamp_unwrapper_half_wrap_guard():
    """The glove's uint32 microsecond counter: a real wrap adds 2^32 us; a small step
    back (frames out of order, a glove reset) must not become a +71.6 min jump."""
    clock = TimestampUnwrapper()
    assert clock.seconds(5_000_000) == pytest.approx(5.0)
    assert clock.seconds(4_990_000) == pytest.approx(4.99)  # 10 ms back: no jump
    assert clock.seconds(2**32 - 1_000) == pytest.approx((2**32 - 1_000) * 1e-6)
    assert clock.seconds(500) == pytest.approx((2**32 + 500) * 1e-6)  # wrapped once
    assert clock.seconds(400) == pytest.approx((2**32 + 400) * 1e-6)  # and no second time
