"""Where ``fdms project`` sends hand targets: JSON lines, UDP JointState, or an LSL outlet.

All three carry the same content; the UDP and LSL forms are JointState-shaped so a
real hand controller can follow them (``name``, ``position``, ``stamp``).

``--out lsl:NAME`` is an outlet of the hand's targets (10 on the paper's hand) that advertises the source's sample
rate (0, LSL's "irregular", when the source does not know it or runs as fast as it can).
``lsl:NAME?coords=1`` adds a second outlet, ``NAME-coords``: the synergy coordinates
``z1..zK`` (NaN past the active unit's own PCs), ``unit`` (automatic selection's unit
as a bit mask, bit i set when finger i -- thumb, index, middle, ring, pinky -- is
Manipulating; NaN without automatic selection) and ``unit_p`` (its posterior). Both
outlets stamp a target's sample with the same ``local_clock()`` time, so a reader can
pair them exactly.
"""

from __future__ import annotations

import contextlib
import json
import math
import socket
import sys
from dataclasses import dataclass
from typing import Any, Protocol, TextIO

from app.streams.base import QueueSource, StreamError
from app.streams.jointstate import encode_jointstate
from app.streams.pipeline import PipelineOutput
from app.streams.spec import LOOPBACK, SourceSpec, SourceSpecError, _parse_host_port, option_bool
from synergies.hand import FINGERS, JOINTS
from synergies.units import parse_unit

OUTPUT_SYNTAX = "jsonl, udp:[HOST:]PORT, lsl:NAME[?coords=1]"
COORDS_SUFFIX = "-coords"
LSL_OPTIONS = ("coords",)
UNIT_ENCODING = "bit i set: finger i is Manipulating (" + ", ".join(FINGERS) + ")"


@dataclass(frozen=True)
class OutputSpec:
    """A parsed ``--out``: ``kind`` is jsonl, udp or lsl."""

    kind: str
    text: str
    host: str = ""
    port: int = 0
    name: str = ""  # LSL stream name
    coords: bool = False  # LSL: also the NAME-coords outlet

    @property
    def lsl_names(self) -> tuple[str, ...]:
        if self.kind != "lsl":
            return ()
        return (self.name, self.name + COORDS_SUFFIX) if self.coords else (self.name,)


def _bad(text: str, why: str) -> StreamError:
    return StreamError(f"bad --out {text!r}: {why}")


def parse_output(text: str) -> OutputSpec:
    """``jsonl``, ``udp:[HOST:]PORT`` or ``lsl:NAME[?coords=1]``; one-line errors."""
    kind, _, rest = text.partition(":")
    if kind == "jsonl" and not rest:
        return OutputSpec("jsonl", text)
    if kind == "udp":
        if "?" in rest:  # else the port parser reads "9000?x=1" as no port at all
            raise _bad(text, f"udp:[HOST:]PORT takes no options ({rest[rest.index('?') :]!r})")
        try:
            host, port = _parse_host_port(rest, text, default_port=None)
        except SourceSpecError as err:
            raise _bad(text, str(err)) from None
        if port == 0:
            raise StreamError(f"--out {text!r}: port 0 is not a destination")
        return OutputSpec("udp", text, host=host or LOOPBACK, port=port)
    if kind == "lsl" and rest.strip():
        name, _, query = rest.partition("?")
        if not name.strip() or any(ord(c) < 32 for c in name):
            raise _bad(text, "expected lsl:NAME with a printable name")
        options: dict[str, str] = {}
        for item in filter(None, query.split("&")):
            key, sep, value = item.partition("=")
            if not sep or key not in LSL_OPTIONS:
                raise _bad(text, f"unknown option {item!r}; valid: coords=0|1")
            options[key] = value
        try:
            coords = option_bool(SourceSpec("lsl", options=options), "coords", False)
        except SourceSpecError as err:
            raise _bad(text, str(err)) from None
        return OutputSpec("lsl", text, name=name, coords=coords)
    raise StreamError(f"unknown output {text!r}; valid: {OUTPUT_SYNTAX}")


def output_rate_hz(source: QueueSource) -> float | None:
    """The rate the source's samples come at in wall-clock time, when it is known: its
    nominal rate (times a replay's speed); None for a source that runs as fast as it
    is read or does not know its rate."""
    rate = source.nominal_rate_hz
    if not source.realtime or rate is None or not math.isfinite(rate) or rate <= 0:
        return None
    speed = getattr(source, "speed", 1.0)
    return rate * (speed if isinstance(speed, float) and speed > 0 else 1.0)


class TargetSink(Protocol):
    def send(self, out: PipelineOutput) -> None: ...
    def flush(self) -> None: ...  # called when no further target is waiting
    def close(self) -> None: ...


def target_record(out: PipelineOutput) -> dict[str, object]:
    record: dict[str, object] = {
        "t": out.t,
        "target": {name: float(v) for name, v in zip(out.joints, out.target, strict=True)},
        "coords": [float(z) for z in out.coords],
    }
    if out.unit is not None:  # automatic selection: the active unit and its posterior
        record["unit"] = out.unit
        record["unit_p"] = round(float(out.unit_p or 0.0), 4)
    return record


class JsonlSink:
    def __init__(self, stream: TextIO | None = None) -> None:
        self.stream = stream or sys.stdout

    def send(self, out: PipelineOutput) -> None:
        self.stream.write(json.dumps(target_record(out), separators=(", ", ": ")) + "\n")

    def flush(self) -> None:
        # A pipe is block-buffered: without this a reader gets lines in 8 KB bursts.
        self.stream.flush()

    def close(self) -> None:
        self.stream.flush()


class UdpSink:
    def __init__(self, host: str, port: int) -> None:
        family = socket.AF_INET6 if ":" in host else socket.AF_INET
        self.sock = socket.socket(family, socket.SOCK_DGRAM)
        self.address = (host, port)

    def send(self, out: PipelineOutput) -> None:
        payload = encode_jointstate(
            out.joints, out.target, out.t, coords=[float(z) for z in out.coords]
        )
        # Nobody listening (ICMP port unreachable) must not stop the pipe.
        with contextlib.suppress(OSError):
            self.sock.sendto(payload, self.address)

    def flush(self) -> None:
        pass  # each datagram is sent at once

    def close(self) -> None:
        self.sock.close()


def unit_mask(unit: str | None) -> float:
    """An FDMS unit as a number (see the module doc); NaN for none."""
    if unit is None:
        return math.nan
    try:
        flags = parse_unit(unit).manipulating
    except (ValueError, TypeError):
        # Another hand's unit (one letter per finger it has): the same bits.
        if not isinstance(unit, str) or not unit or set(unit) - set("MF"):
            return math.nan
        flags = tuple(letter == "M" for letter in unit)
    return float(sum(1 << i for i, m in enumerate(flags) if m))


def _channel(channels: Any, label: str, kind: str, unit: str) -> None:
    ch = channels.append_child("channel")
    ch.append_child_value("label", label)
    ch.append_child_value("type", kind)
    ch.append_child_value("unit", unit)


class LslSink:
    def __init__(
        self,
        name: str,
        rate_hz: float | None = None,
        *,
        coords_channels: int = 0,
        joints: tuple[str, ...] = JOINTS,
    ) -> None:
        """``rate_hz`` None: an irregular rate; ``coords_channels`` > 0: the coordinates
        outlet too, with that many ``z`` channels; ``joints``: the hand's joint names."""
        from app.streams.sources.lsl import import_pylsl

        self._pylsl = pylsl = import_pylsl()
        rate = float(rate_hz) if rate_hz else pylsl.IRREGULAR_RATE
        # "MoCap" with a per-channel label/type/unit is the XDF meta-data convention for
        # kinematic streams, which LabRecorder and the XDF readers understand.
        info = pylsl.StreamInfo(name, "MoCap", len(joints), rate, "float32", f"fdms-{name}")
        channels = info.desc().append_child("channels")
        for joint in joints:
            _channel(channels, joint, "JointAngle", "radians")
        self.outlet = pylsl.StreamOutlet(info)
        self.coords_outlet: Any = None
        self._k = coords_channels
        if coords_channels > 0:
            cname = name + COORDS_SUFFIX
            n = coords_channels + 2
            cinfo = pylsl.StreamInfo(cname, "Synergy", n, rate, "float32", f"fdms-{cname}")
            desc = cinfo.desc()
            channels = desc.append_child("channels")
            for i in range(coords_channels):
                _channel(channels, f"z{i + 1}", "SynergyCoordinate", "")
            _channel(channels, "unit", "FdmsUnit", "bitmask")
            _channel(channels, "unit_p", "Probability", "")
            desc.append_child_value("unit_encoding", UNIT_ENCODING)
            desc.append_child_value("targets_stream", name)
            self.coords_outlet = pylsl.StreamOutlet(cinfo)

    def send(self, out: PipelineOutput) -> None:
        # An explicit pylsl.local_clock() stamp, the clock every LSL inlet and LabRecorder
        # synchronise on (and one for both outlets). out.t is the source's own clock
        # (a replay starts at 0), which would put the samples minutes into the past.
        stamp = self._pylsl.local_clock()
        self.outlet.push_sample([float(v) for v in out.target], stamp)
        if self.coords_outlet is not None:
            z = [float(v) for v in out.coords[: self._k]]
            z += [math.nan] * (self._k - len(z))
            p = math.nan if out.unit_p is None else float(out.unit_p)
            self.coords_outlet.push_sample([*z, unit_mask(out.unit), p], stamp)

    def flush(self) -> None:
        pass  # push_sample sends at once (pushthrough)

    def close(self) -> None:
        del self.outlet
        self.coords_outlet = None


def open_sink(
    out: str | OutputSpec,
    rate_hz: float | None = None,
    *,
    coords_channels: int = 0,
    joints: tuple[str, ...] = JOINTS,
) -> TargetSink:
    """The sink for ``out``; an LSL outlet advertises ``rate_hz`` (see
    :func:`output_rate_hz`) and, with ``?coords=1``, has ``coords_channels`` z channels
    (at least 1); its channels are ``joints`` (the hand's)."""
    spec = out if isinstance(out, OutputSpec) else parse_output(out)
    if spec.kind == "jsonl":
        return JsonlSink()
    if spec.kind == "udp":
        return UdpSink(spec.host, spec.port)
    return LslSink(
        spec.name,
        rate_hz,
        coords_channels=max(coords_channels, 1) if spec.coords else 0,
        joints=joints,
    )
