"""UDP JointState source end to end on loopback: good samples, every kind of bad one,
a 10,000-sample burst, dropout and recovery, and ``fdms project`` fed garbage."""

from __future__ import annotations

import json
import math
import signal
import socket
import subprocess
import sys
import threading
import time

import numpy as np
import pytest
from conftest import as_from_a_terminal
from glove_loop import WAIT, wait_for

from app.streams.base import StreamUnavailableError
from app.streams.registry import open_source
from synergies.glove import GLOVE_22
from synergies.hand import JOINTS


def msg(names, positions, stamp) -> bytes:
    return json.dumps({"name": list(names), "position": list(positions), "stamp": stamp}).encode()


@pytest.fixture
def udp():
    source = open_source("udp:127.0.0.1:0")
    sender = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)

    def send(data: bytes) -> None:
        sender.sendto(data, source.address)

    yield source, send
    sender.close()
    source.close()


def test_binds_loopback_by_default():
    with open_source("udp:0") as source:
        assert source.address[0] == "127.0.0.1"


def test_hand_and_glove_samples_arrive_in_canonical_order(udp):
    source, send = udp
    q = np.linspace(0.1, 1.0, 10)
    order = list(reversed(range(10)))
    send(msg([JOINTS[i] for i in order], [q[i] for i in order], 1.0))
    send(
        json.dumps(
            {
                "name": list(GLOVE_22),
                "position": [0.5] * 22,
                "unit": "normalized",
                "header": {"stamp": {"sec": 2, "nanosec": 500}},
            }
        ).encode()
    )
    send(msg(GLOVE_22, [0.2] * 22, {"secs": 3, "nsecs": 0}))
    assert wait_for(lambda: source.stats().queued == 3)
    hand, raw, glove = source.drain()
    assert hand.kind == "hand" and hand.names == JOINTS and np.array_equal(hand.values, q)
    assert raw.kind == "raw" and raw.t == pytest.approx(2.0000005)
    assert glove.kind == "glove" and glove.t == 3.0


BAD = {
    "garbage": [
        b"\xff\xfe not json",
        b"[1, 2, 3]",
        b'{"name": "x"}',
        b'{"name": [1], "position": [1]}',
        # Legal JSON integers beyond a float's range (before, they stopped the reader).
        msg(JOINTS, [0.1] * 10, 10**400),
        msg(JOINTS, [0.1] * 10, {"sec": 1, "nanosec": -(10**400)}),
    ],
    "truncated": [b'{"name": ["thumb_rot"], "position": [0.'],
    "wrong_length": [msg(JOINTS, [0.1] * 9, 5.0), msg(JOINTS[:5], [0.1] * 5, 5.0)],
    "unknown_joint_names": [msg(["elbow"] + list(JOINTS[1:]), [0.1] * 10, 5.0)],
    "nan": [msg(JOINTS, [math.nan] + [0.1] * 9, 5.0)],
    "inf": [msg(JOINTS, [math.inf] + [0.1] * 9, 5.0)],
    "out_of_range": [msg(JOINTS, [1e6] + [0.1] * 9, 5.0), msg(JOINTS, [10**400] + [0.1] * 9, 5.0)],
}


def test_every_bad_input_is_dropped_and_counted_by_reason(udp):
    source, send = udp
    send(msg(JOINTS, [0.1] * 10, 4.0))
    for items in BAD.values():
        for item in items:
            send(item)
    send(msg(JOINTS, [0.2] * 10, 4.0))  # duplicate timestamp
    send(msg(JOINTS, [0.2] * 10, 3.0))  # backward timestamp
    send(msg(JOINTS, [0.3] * 10, 6.0))
    total = 4 + sum(len(v) for v in BAD.values())
    assert wait_for(lambda: source.stats().received == total)
    stats = source.stats()
    expected = {reason: len(items) for reason, items in BAD.items()}
    expected |= {"duplicate_timestamp": 1, "backward_timestamp": 1}
    assert stats.dropped == expected
    good = source.drain()
    assert [s.t for s in good] == [4.0, 6.0]
    assert stats.received == stats.accepted + stats.dropped_total + stats.queued


def test_burst_of_10000_keeps_freshest_and_counts_overflow(udp):
    source, send = udp
    for i in range(10_000):
        send(msg(JOINTS, [0.5] * 10, float(i)))
    # The kernel may lose datagrams of a burst before we see them (not countable);
    # a sentinel sent after the burst shows when the reader has seen all that came.
    k = 0

    def sentinel_seen() -> bool:
        nonlocal k
        k += 1
        send(msg(JOINTS, [0.5] * 10, 1e6 + k))
        latest = source.peek_latest()
        return latest is not None and latest.t > 1e6

    assert wait_for(sentinel_seen)
    stats = source.stats()
    assert stats.received > 1024 and stats.accepted == 0
    assert stats.queued == 1024  # the queue holds the freshest samples ...
    assert stats.dropped == {
        "burst_overflow": stats.received - stats.queued
    }  # ... the rest are counted
    samples = source.drain()
    assert all(b.t > a.t for a, b in zip(samples, samples[1:], strict=False))


def test_dropout_flags_lost_and_recovers(udp):
    source, send = udp
    assert source.lost  # nothing yet
    send(msg(JOINTS, [0.1] * 10, 1.0))
    assert wait_for(lambda: not source.lost)
    assert wait_for(lambda: source.lost)  # 200 ms without a sample
    # a restarted sender whose clock starts over is accepted after the gap
    send(msg(JOINTS, [0.1] * 10, 0.5))
    assert wait_for(lambda: not source.lost)
    assert source.stats().lost_events == 1
    assert source.stats().dropped == {}


def test_port_in_use_is_a_clear_error(udp, capsys):
    source, _ = udp
    with pytest.raises(StreamUnavailableError, match="cannot listen") as caught:
        open_source(f"udp:{source.address[1]}")
    assert not isinstance(caught.value, ValueError)  # an `except ValueError` must not eat it
    from app.cli import main

    # a runtime failure: exit 1, one line
    assert main(["project", "--source", f"udp:{source.address[1]}", "--seconds", "1"]) == 1
    out, err = capsys.readouterr()
    assert out == "" and err.count("\n") == 1
    assert err.startswith("fdms project: error: cannot listen on udp")


def _free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_fdms_project_on_udp_survives_garbage_dropout_and_ctrl_c(tmp_path):
    port = _free_udp_port()
    out_path = tmp_path / "out.jsonl"
    out_file = out_path.open("w")
    proc = subprocess.Popen(
        [sys.executable, "-m", "app.cli", "project", "--source", f"udp:{port}"]
        + ["--synergy", "fdms:MFFFF", "--pcs", "2", "--seconds", "60"],
        stdout=out_file,
        stderr=subprocess.PIPE,
        text=True,
        preexec_fn=as_from_a_terminal,
    )
    err_lines: list[str] = []
    reader = threading.Thread(target=lambda: err_lines.extend(proc.stderr), daemon=True)
    reader.start()
    sender = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    t = 0.0

    def send_until(predicate) -> bool:
        """Garbage and a good sample, paced like a 100 Hz glove, until predicate holds."""
        nonlocal t
        deadline = time.monotonic() + WAIT
        while not predicate():
            if time.monotonic() > deadline or proc.poll() is not None:
                return False
            t += 0.01
            sender.sendto(b"\x00garbage{", ("127.0.0.1", port))
            sender.sendto(msg(JOINTS, [0.3] * 10, t), ("127.0.0.1", port))
            time.sleep(0.01)
        return True

    try:
        assert send_until(lambda: out_path.stat().st_size > 20_000)  # targets flowing
        # the sender goes quiet: the pipe reports the loss, holds, and keeps running
        assert wait_for(lambda: any("stream lost" in line for line in err_lines))
        assert proc.poll() is None
        assert send_until(lambda: any("stream recovered" in line for line in err_lines))
        proc.send_signal(signal.SIGINT)  # Ctrl-C: stop, still print the summary
        proc.wait(timeout=WAIT)
    finally:
        sender.close()
        if proc.poll() is None:
            proc.kill()
        out_file.close()
    reader.join(WAIT)
    assert proc.returncode == 130, err_lines
    lines = out_path.read_text().strip().splitlines()
    summary = json.loads(lines[-1])["summary"]
    targets = [json.loads(line) for line in lines[:-1]]
    assert set(targets[0]["target"]) == set(JOINTS) and len(targets[0]["coords"]) == 2
    assert summary["dropped"].get("garbage", 0) >= 10
    assert summary["accepted"] == len(targets)
    assert summary["received"] == summary["accepted"] + sum(summary["dropped"].values())
