"""LSL outlet -> our inlet source, on this machine only.

liblsl reads its configuration once, on first use; the file written here keeps
discovery on the loopback interface and in a session of its own, so the test neither
leaves this machine nor sees other people's streams.
"""

from __future__ import annotations

import functools
import json
import os
import re
import signal
import subprocess
import sys
import tempfile
import threading
import time
import uuid

_CFG = os.path.join(tempfile.mkdtemp(prefix="fdms-lsl-"), "lsl_api.cfg")
with open(_CFG, "w") as _f:
    _f.write(
        "[ports]\nIPv6 = disable\n"
        "[multicast]\nResolveScope = machine\n"
        f"[lab]\nKnownPeers = {{127.0.0.1}}\nSessionID = fdms-test-{os.getpid()}\n"
    )
os.environ.setdefault("LSLAPICFG", _CFG)

import numpy as np  # noqa: E402
import pylsl  # noqa: E402
import pytest  # noqa: E402
from glove_loop import wait_for as glove_wait_for  # noqa: E402

from app.streams.base import StreamError  # noqa: E402
from app.streams.registry import open_source  # noqa: E402
from app.streams.sources.lsl import layout_for  # noqa: E402
from synergies.glove import GLOVE_22  # noqa: E402
from synergies.hand import JOINTS  # noqa: E402

WAIT = 30.0
# The glove tests' waiting, with this module's hang guard.
wait_for = functools.partial(glove_wait_for, timeout=WAIT)


def make_outlet(
    name: str, labels, unit: str, source_id: str = "", channel_format: str = "float32"
) -> pylsl.StreamOutlet:
    info = pylsl.StreamInfo(name, "Glove", len(labels), 100.0, channel_format, source_id or name)
    channels = info.desc().append_child("channels")
    for label in labels:
        ch = channels.append_child("channel")
        ch.append_child_value("label", label)
        ch.append_child_value("unit", unit)
    return pylsl.StreamOutlet(info)


def test_lsl_hand_stream_resolved_by_name_with_labels_in_any_order():
    name = f"fdms-hand-{uuid.uuid4().hex[:8]}"
    order = list(reversed(JOINTS))
    outlet = make_outlet(name, order, "radians")
    with open_source(f"lsl:{name}") as source:
        q = np.linspace(0.05, 0.5, 10)
        sent = 0

        def got_some() -> bool:
            nonlocal sent
            outlet.push_sample([float(q[JOINTS.index(j)]) for j in order])
            sent += 1
            return source.stats().queued >= 5

        assert wait_for(got_some)
        sample = source.read()
        assert sample.kind == "hand" and sample.names == JOINTS
        assert np.allclose(sample.values, q, atol=1e-6)  # float32 on the wire
        assert not source.lost
        assert "connected" in source.stats().status
        assert source.nominal_rate_hz == 100.0  # from the stream info, for --lowpass


def test_lsl_raw_glove_stream_resolved_by_source_id_and_bad_values_counted():
    name = f"fdms-glove-{uuid.uuid4().hex[:8]}"
    sid = f"sid-{uuid.uuid4().hex[:8]}"
    outlet = make_outlet(name, GLOVE_22, "normalized", source_id=sid)
    with open_source(f"lsl:{sid}") as source:

        def connected() -> bool:
            outlet.push_sample([0.5] * 22)
            return source.stats().queued >= 1

        assert wait_for(connected)
        outlet.push_sample([float("nan")] + [0.5] * 21)
        outlet.push_sample([2.0] + [0.5] * 21)  # beyond the 0..1 reading range
        assert wait_for(lambda: source.stats().dropped == {"nan": 1, "out_of_range": 1})
        sample = source.read()
        assert sample.kind == "raw" and sample.names == GLOVE_22


def test_a_stream_of_text_is_dropped_and_counted_and_the_reader_goes_on():
    """Before, the first value that was not a number ("x") stopped the reader for good."""
    name = f"fdms-text-{uuid.uuid4().hex[:8]}"
    outlet = make_outlet(name, JOINTS, "radians", channel_format="string")
    with open_source(f"lsl:{name}") as source:

        def dropped_some() -> bool:
            outlet.push_sample(["0.1"] * 9 + ["x"])
            return source.stats().dropped.get("garbage", 0) >= 3

        assert wait_for(dropped_some)
        stats = source.stats()
        assert "sends text, not numbers" in stats.status and source.error is None
        assert stats.accepted == 0


def test_channel_layouts_without_labels_and_unusable_ones():
    assert layout_for(("",) * 22, "", 22)[1] == "glove"
    assert layout_for(("",) * 10, "", 10)[0] == JOINTS
    assert layout_for(("",) * 7, "", 7).value == "wrong_length"
    assert layout_for(("a",) * 10, "", 10).value == "unknown_joint_names"


def test_project_lsl_output_is_a_labelled_outlet_an_inlet_can_follow():
    from app.streams.outputs import open_sink
    from app.streams.pipeline import PipelineOutput

    name = f"fdms-out-{uuid.uuid4().hex[:8]}"
    sink = open_sink(f"lsl:{name}")
    try:
        found = pylsl.resolve_bypred(f"name='{name}'", 1, WAIT)
        assert found
        inlet = pylsl.StreamInlet(found[0])
        labels = []
        ch = inlet.info(timeout=WAIT).desc().child("channels").child("channel")
        while not ch.empty():
            labels.append(ch.child_value("label"))
            ch = ch.next_sibling("channel")
        assert tuple(labels) == JOINTS
        info = inlet.info(timeout=WAIT)
        assert info.type() == "MoCap"
        ch = info.desc().child("channels").child("channel")
        assert ch.child_value("type") == "JointAngle" and ch.child_value("unit") == "radians"
        target = np.linspace(0.1, 1.0, 10)
        # The source's clock starts at 0 (a replay): the stamps must not follow it.
        out = PipelineOutput(0.01, None, target, target, np.zeros(2), 0.0)
        got = None
        stamp = 0.0
        before = pylsl.local_clock()

        def received() -> bool:
            nonlocal got, stamp
            sink.send(out)
            got, stamp = inlet.pull_sample(timeout=0.05)
            return got is not None

        assert wait_for(received)
        after = pylsl.local_clock()
        assert np.allclose(got, target, atol=1e-6)
        # On the sender's local_clock (same machine: the inlet's clock too), between the
        # first push and the read; time_correction() is what LabRecorder would add.
        assert before <= stamp + inlet.time_correction(timeout=WAIT) <= after + 1e-3
    finally:
        sink.close()


# ---- QA: a stream that is not there, and liblsl's log line ------------------------------


def test_unknown_stream_is_a_clear_error_when_opened():
    name = f"fdms-nosuch-{uuid.uuid4().hex[:8]}"
    with pytest.raises(StreamError, match=f"no LSL stream named '{name}' found within 0.5 s"):
        open_source(f"lsl:{name}?timeout=0.5")


def test_project_on_an_unknown_stream_exits_2_before_any_output(capsys):
    from app.cli import main

    name = f"fdms-nosuch-{uuid.uuid4().hex[:8]}"
    assert main(["project", "--source", f"lsl:{name}?timeout=0.5", "--seconds", "2"]) == 2
    out, err = capsys.readouterr()
    assert out == ""
    assert err.strip() == err.strip().splitlines()[0]  # one line
    assert err.startswith(f"fdms project: error: no LSL stream named '{name}' found within")


def test_timeout_0_waits_for_the_stream_in_the_background():
    name = f"fdms-later-{uuid.uuid4().hex[:8]}"
    with open_source(f"lsl:{name}?timeout=0") as source:
        assert source.lost and "resolving" in source.stats().status
        outlet = make_outlet(name, JOINTS, "radians")  # the outlet appears afterwards

        def got_one() -> bool:
            outlet.push_sample([0.2] * 10)
            return source.stats().queued >= 1

        assert wait_for(got_one)


def test_liblsl_info_log_line_is_silenced():
    # A fresh process with this module's loopback-only configuration (no [log] section).
    env = {**os.environ, "LSLAPICFG": os.environ["LSLAPICFG"]}
    name = f"fdms-nosuch-{uuid.uuid4().hex[:8]}"
    result = subprocess.run(
        [sys.executable, "-m", "app.cli", "project", "--source", f"lsl:{name}?timeout=0.3"],
        capture_output=True,
        text=True,
        env=env,
        timeout=WAIT,
    )
    assert result.returncode == 2
    assert "INFO|" not in result.stderr, result.stderr
    assert len(result.stderr.strip().splitlines()) == 1, result.stderr


# ---- issue 21: the inlet without bursts, the outlet's rate, the coordinates outlet -------


def _labels(info: pylsl.StreamInfo) -> list[str]:
    labels = []
    ch = info.desc().child("channels").child("channel")
    while not ch.empty():
        labels.append(ch.child_value("label"))
        ch = ch.next_sibling("channel")
    return labels


def test_the_inlet_hands_on_each_sample_as_it_arrives_not_in_bursts():
    """Samples pushed 10 ms apart reach the queue one by one: each has its own arrival
    time. The old pull_chunk(timeout=0.05) waited its whole 50 ms and handed on ~5 at
    once, sharing one arrival time (at most ~n/5 distinct ones)."""
    name = f"fdms-burst-{uuid.uuid4().hex[:8]}"
    outlet = make_outlet(name, JOINTS, "radians")
    with open_source(f"lsl:{name}") as source:

        def connected() -> bool:
            outlet.push_sample([0.2] * 10)
            return source.stats().queued >= 1

        assert wait_for(connected)
        assert wait_for(lambda: not source.drain() and source.stats().queued == 0)
        n = 40
        for _ in range(n):
            outlet.push_sample([0.3] * 10)
            time.sleep(0.01)
        assert wait_for(lambda: source.stats().queued >= n)
        arrivals = {sample.received_at for sample in source.drain()}
        assert len(arrivals) >= n // 2, len(arrivals)


def test_project_from_lsl_writes_each_line_when_its_sample_arrives():
    """Through ``fdms project --source lsl:`` into a pipe: each line comes out before the
    next sample is pushed (a block-buffered stdout would hold them back), and its ``t``
    is the sample's LSL time stamp (our push time: same machine, same clock)."""
    name = f"fdms-pipe-{uuid.uuid4().hex[:8]}"
    outlet = make_outlet(name, JOINTS, "radians")
    # As a user's shell runs it: stdout to a pipe is block-buffered unless told otherwise.
    env = {k: v for k, v in os.environ.items() if k != "PYTHONUNBUFFERED"}
    proc = subprocess.Popen(
        [sys.executable, "-m", "app.cli", "project", "--source", f"lsl:{name}?timeout=30",
         "--seconds", "600"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env,
    )  # fmt: skip
    lines: list[dict] = []
    reader = threading.Thread(
        target=lambda: [lines.append(json.loads(line)) for line in proc.stdout], daemon=True
    )
    reader.start()
    try:

        def first_line() -> bool:
            outlet.push_sample([0.2] * 10)
            return bool(lines)

        assert wait_for(first_line)
        time.sleep(0.3)  # let the warm-up lines drain before pairing one push to one line
        for i in range(5):
            seen = len(lines)
            stamp = pylsl.local_clock()
            outlet.push_sample([0.1 + 0.05 * i] * 10, stamp)
            assert wait_for(lambda seen=seen: len(lines) > seen), f"line {i} held back"
            assert lines[-1]["t"] == pytest.approx(stamp, abs=1e-3)
    finally:
        proc.send_signal(signal.SIGTERM)
        proc.wait(WAIT)
        reader.join(WAIT)
    assert proc.returncode == 143 and "summary" in lines[-1]


def test_project_outlets_advertise_the_source_rate_and_carry_coordinates_and_unit():
    name = f"fdms-rate-{uuid.uuid4().hex[:8]}"
    proc = subprocess.Popen(
        [sys.executable, "-m", "app.cli", "project", "--source", "synthetic:switch?rate=40",
         "--synergy", "auto", "--out", f"lsl:{name}?coords=1", "--seconds", "600"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    try:
        found = {}
        for stream in (name, f"{name}-coords"):
            infos = pylsl.resolve_bypred(f"name='{stream}'", 1, WAIT)
            assert infos, stream
            found[stream] = infos[0]
        assert found[name].nominal_srate() == 40.0  # the source's rate, not 100
        coords_info = found[f"{name}-coords"]
        assert coords_info.nominal_srate() == 40.0 and coords_info.type() == "Synergy"
        targets = pylsl.StreamInlet(found[name])
        coords = pylsl.StreamInlet(coords_info)
        labels = _labels(coords.info(timeout=WAIT))
        k = len(labels) - 2
        assert labels == [f"z{i + 1}" for i in range(k)] + ["unit", "unit_p"]
        assert k == 4  # the most PCs any unit has under automatic selection (MMMFF)
        got_t: dict[float, list[float]] = {}
        got_c: dict[float, list[float]] = {}

        def both() -> bool:
            for inlet, into in ((targets, got_t), (coords, got_c)):
                sample, stamp = inlet.pull_sample(timeout=0.05)
                if stamp is not None:
                    into[stamp] = sample
            return len(set(got_t) & set(got_c)) >= 20

        assert wait_for(both)
        for stamp in set(got_t) & set(got_c):  # one stamp for a target and its coords
            z, unit, unit_p = got_c[stamp][:k], got_c[stamp][k], got_c[stamp][k + 1]
            assert unit == int(unit) and 1 <= unit <= 31  # a unit with an M finger
            assert 0.0 <= unit_p <= 1.0
            assert len(got_t[stamp]) == 10
            finite = np.isfinite(z)  # the active unit's PCs, then NaN
            used = int(finite.sum())
            assert used >= 1 and finite[:used].all() and not finite[used:].any()
    finally:
        proc.send_signal(signal.SIGTERM)
        proc.wait(WAIT)
    assert proc.returncode == 143
    assert "opens LSL outlets" in proc.stderr.read()


def test_output_specs_and_the_unit_mask():
    from app.streams.outputs import open_sink, parse_output, unit_mask

    spec = parse_output("lsl:Hand?coords=1")
    assert (spec.name, spec.coords, spec.lsl_names) == ("Hand", True, ("Hand", "Hand-coords"))
    assert parse_output("lsl:Hand").lsl_names == ("Hand",)
    for bad, message in [
        ("lsl:Hand?coords=2", "must be 0 or 1"),
        ("lsl:Hand?rate=40", "valid: coords=0|1"),
        ("lsl:?coords=1", "printable name"),
        ("udp:0", "port 0"),
    ]:
        with pytest.raises(StreamError, match=re.escape(message)):
            open_sink(bad)
    assert unit_mask("MFFFF") == 1.0 and unit_mask("FFFFM") == 16.0
    assert unit_mask("MMMFF") == 7.0 and np.isnan(unit_mask(None))
