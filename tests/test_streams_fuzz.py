"""Hypothesis fuzz of every stream parser: any input gives a result or a counted drop
reason (or, for user-written specs and files, a one-line FdmsError), never a crash."""

from __future__ import annotations

import contextlib
import json
import time

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from app.streams.base import Sample
from app.streams.calibration import Calibration
from app.streams.cyberglove import protocol as p
from app.streams.cyberglove.session import GloveOptions, GloveSession
from app.streams.drops import DropReason
from app.streams.gate import SampleGate
from app.streams.jointstate import decode_jointstate
from app.streams.pipeline import Pipeline
from app.streams.retarget import RetargetMap
from app.streams.spec import KIND_SYNTAX, SourceSpec, parse_source_spec
from synergies.database import SynergyDatabase
from synergies.datasets import grasp_set
from synergies.errors import FdmsError
from synergies.glove import GLOVE_22
from synergies.hand import HAND, JOINTS
from synergies.switching import SynergySwitcher

FUZZ = settings(max_examples=200, deadline=None, suppress_health_check=[HealthCheck.too_slow])

spec_text = st.one_of(
    st.text(max_size=40),
    st.builds(
        lambda k, sep, rest: k + sep + rest,
        st.sampled_from(list(KIND_SYNTAX) + ["SYNTHETIC", "udp ", "tcp"]),
        st.sampled_from([":", "", "::", ":[", "?"]),
        st.text(alphabet="0123456789abc:.[]?=&/-_ ", max_size=20),
    ),
)


@FUZZ
@given(spec_text)
def test_source_spec_parser_never_crashes(text):
    try:
        spec = parse_source_spec(text)
    except FdmsError as err:
        assert "\n" not in str(err)
        return
    assert isinstance(spec, SourceSpec) and spec.kind in KIND_SYNTAX
    if spec.kind in ("udp", "cyberglove-wifi"):
        assert 0 <= spec.port <= 65535 and spec.host


fmt_strategy = st.builds(
    p.FrameFormat, st.sampled_from([18, 22]), st.booleans(), st.booleans(), st.booleans()
)


@FUZZ
@given(fmt_strategy, st.lists(st.binary(max_size=80), max_size=12))
def test_frame_parser_takes_any_bytes_in_any_chunks(fmt, chunks):
    parser = p.FrameParser(fmt)
    for chunk in chunks:
        for item in parser.feed(chunk):
            if isinstance(item, DropReason):
                continue
            assert item.values.shape == (fmt.n_sensors,)
            assert np.all((item.values >= 0) & (item.values <= 1))
    assert parser.pending() < fmt.frame_len + p.FrameParser.MAX_BUFFER


@FUZZ
@given(fmt_strategy, st.binary(max_size=60), st.integers(1, 7), st.data())
def test_frame_parser_recovers_valid_frames_after_garbage(fmt, junk, n_frames, data):
    top = 4094 if fmt.sixteen_bit else 255
    frames = [
        np.array(
            data.draw(st.lists(st.integers(1, top), min_size=fmt.n_sensors, max_size=fmt.n_sensors))
        )
        for _ in range(n_frames)
    ]
    # a pause on the line lets the parser settle on the first real header
    stream = b"".join(p.encode_frame(b"S", c, fmt, 123, 1) for c in frames)
    cut = data.draw(st.integers(0, len(stream)))
    parser = p.FrameParser(fmt)
    items = (
        parser.feed(junk.replace(b"S", b"s").replace(b"G", b"g"))
        + parser.feed(stream[:cut])
        + parser.feed(stream[cut:])
    )
    got = [i for i in items if not isinstance(i, DropReason)]
    assert len(got) == n_frames
    scale = 4093.0 if fmt.sixteen_bit else 254.0
    for frame, counts in zip(got, frames, strict=False):
        assert np.allclose(frame.values, (counts - 1) / scale)
        assert frame.timestamp_us == (123 if fmt.timestamp else None)


# Integers beyond a float's range too: legal JSON, and float() raises on them.
integers = st.integers() | st.integers(min_value=2**1024, max_value=10**400).map(
    lambda n: n if n % 2 else -n
)
json_values = st.recursive(
    st.none() | st.booleans() | st.floats(allow_nan=True) | integers | st.text(max_size=8),
    lambda children: (
        st.lists(children, max_size=4) | st.dictionaries(st.text(max_size=8), children, max_size=4)
    ),
    max_leaves=20,
)
jointstate_like = st.fixed_dictionaries(
    {
        "name": st.one_of(
            st.lists(st.sampled_from(JOINTS + GLOVE_22 + ("elbow",)), max_size=24),
            st.just(list(JOINTS)),
            json_values,
        ),
        "position": st.one_of(
            st.lists(st.floats(allow_nan=True) | st.none() | integers, max_size=24),
            json_values,
        ),
    },
    optional={"stamp": json_values, "header": json_values, "unit": json_values},
)


@FUZZ
@given(st.one_of(st.binary(max_size=200), jointstate_like.map(lambda m: json.dumps(m).encode())))
def test_jointstate_decoder_never_crashes(data):
    result = decode_jointstate(data, 0.0)
    if isinstance(result, DropReason):
        return
    assert isinstance(result, Sample)
    assert result.values.shape == (len(result.names),)
    gate = SampleGate()
    gate.check(result.t, result.values, result.names, result.kind)


@FUZZ
@given(json_values)
def test_calibration_and_retarget_loaders_reject_bad_data_with_fdms_errors(data):
    for loader in (Calibration.from_dict, RetargetMap.from_dict):
        try:
            loader(data)
        except FdmsError as err:
            assert "\n" not in str(err)


@FUZZ
@given(
    st.lists(st.sampled_from(list(Calibration.default(22).to_dict()["sensors"])), max_size=30),
    st.floats(allow_nan=True, allow_infinity=True) | integers,
)
def test_calibration_loader_with_near_valid_files(drop, value):
    d = Calibration.default(22).to_dict()
    for name in drop[:3]:
        d["sensors"].pop(name, None)
    if drop:
        d["sensors"].setdefault(drop[-1], {"gain": 1.0, "offset": 0.0})["gain"] = value
    with contextlib.suppress(FdmsError):
        Calibration.from_dict(d)


@FUZZ
@given(
    st.sampled_from(["weight", "offset", "lowpass_hz"]),
    st.floats(allow_nan=True, allow_infinity=True) | integers | json_values,
)
def test_retarget_loader_with_near_valid_files(field, value):
    d = RetargetMap.default(22).to_dict()
    if field == "weight":
        d["joints"]["index_mcp"]["IndexMPJ"] = value
    elif field == "offset":
        d["offset"] = {"thumb_rot": value}
    else:
        d["lowpass_hz"] = value
    try:
        retarget = RetargetMap.from_dict(d)
    except FdmsError as err:
        assert "\n" not in str(err)
    else:
        assert np.all(np.isfinite(retarget.matrix)) and np.all(np.isfinite(retarget.offset))


class _BytesTransport:
    """In-memory glove replies for the command/reply parser (the real links are tested
    end to end in test_streams_cyberglove)."""

    def __init__(self, data: bytes) -> None:
        self.data = data

    def write(self, data: bytes) -> None:
        pass

    def read(self, max_bytes: int, timeout: float) -> bytes:
        out, self.data = self.data[:max_bytes], self.data[max_bytes:]
        return out


@settings(max_examples=100, deadline=None)
@given(st.binary(max_size=40))
def test_glove_reply_parser_finds_the_reply_behind_any_noise(noise):
    session = GloveSession(_BytesTransport(b""), GloveOptions())
    session._pending += noise + b"?S\x16\x00"
    clean = b"?" not in noise and b"e" not in noise
    try:
        got = session._reply(b"?S", 1, timeout=0.01)
    except FdmsError:
        assert not clean  # an "e?" error reply in the noise, or noise that ate the prefix
        return
    assert len(got) == 1
    if clean:
        assert got == b"\x16"


_DB = None


def _switcher() -> SynergySwitcher:
    global _DB
    _DB = _DB or SynergyDatabase.build(grasp_set())
    return SynergySwitcher(_DB, "fdms:MMFFF", pcs=2, posture=HAND.flat_posture())


@FUZZ
@given(
    st.sampled_from(["raw", "glove", "hand"]),
    st.lists(st.floats(allow_nan=True, allow_infinity=True), min_size=10, max_size=22),
)
def test_pipeline_takes_any_gated_sample_and_keeps_the_hand_in_limits(kind, values):
    names = JOINTS if kind == "hand" else GLOVE_22
    values = (values * 3)[: len(names)]
    arr = np.array(values, dtype=float)
    if SampleGate().check(1.0, arr, names, kind) is not None:
        return  # the source would have dropped it
    out = Pipeline(_switcher()).process(Sample(1.0, arr, names, kind, time.perf_counter()))
    if out is not None:
        assert np.all(out.target >= HAND.lower) and np.all(out.target <= HAND.upper)
        assert np.all(np.isfinite(out.coords))


@FUZZ
@given(fmt_strategy, st.binary(max_size=120))
def test_decode_frame_of_any_bytes(fmt, data):
    result = p.decode_frame(data, fmt)
    if not isinstance(result, DropReason):
        assert result.values.shape == (fmt.n_sensors,)


def test_sixteen_bit_values_beyond_12_bits_are_out_of_range_and_zero_is_invalid():
    fmt = p.FrameFormat(18, sixteen_bit=True)
    assert (
        p.decode_frame(p.encode_frame(b"G", [4095] + [1] * 17, fmt), fmt) is DropReason.OUT_OF_RANGE
    )
    assert p.decode_frame(p.encode_frame(b"G", [0] + [1] * 17, fmt), fmt) is DropReason.INVALID_BYTE
    ok = p.decode_frame(p.encode_frame(b"G", [4094] + [1] * 17, fmt), fmt)
    assert ok.values[0] == 1.0 and ok.values[1] == 0.0


def test_glove_timestamps_unwrap_across_the_32_bit_wrap():
    clock = p.TimestampUnwrapper()
    near = (1 << 32) - 1000
    assert clock.seconds(near) == pytest.approx(near * 1e-6)
    assert clock.seconds(500) == pytest.approx(((1 << 32) + 500) * 1e-6)


@FUZZ
@given(st.text(max_size=30).filter(lambda s: not s.startswith("lsl:")))
def test_output_spec_parser_never_crashes(text):
    from app.streams.outputs import open_sink

    try:
        sink = open_sink(text)
    except FdmsError as err:
        assert "\n" not in str(err)
        return
    sink.close()


@FUZZ
@given(
    st.lists(st.sampled_from(JOINTS + GLOVE_22 + ("", "x")), max_size=24),
    st.sampled_from(["", "radians", "normalized"]),
    st.integers(0, 30),
)
def test_lsl_channel_layout_parser(labels, unit, n):
    from app.streams.sources.lsl import layout_for

    result = layout_for(tuple(labels), unit, n)
    if not isinstance(result, DropReason):
        names, kind, cols = result
        assert len(names) == len(cols) == n
