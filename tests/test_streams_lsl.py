"""LSL outlet -> our inlet source, on this machine only.

liblsl reads its configuration once, on first use; the file written here keeps
discovery on the loopback interface and in a session of its own, so the test neither
leaves this machine nor sees other people's streams.
"""

from __future__ import annotations

import functools
import os
import subprocess
import sys
import tempfile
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


def make_outlet(name: str, labels, unit: str, source_id: str = "") -> pylsl.StreamOutlet:
    info = pylsl.StreamInfo(name, "Glove", len(labels), 100.0, "float32", source_id or name)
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
