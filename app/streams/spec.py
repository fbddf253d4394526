"""The source syntax every ``fdms`` command shares, parsed into a :class:`SourceSpec`.

::

    sliders                         the dashboard's PC sliders (no stream)
    synthetic[:SCENARIO]            simulated CyberGlove: grasps, scissors, switch, spray, pen
    recording:PATH                  replay of an MCAP recording (sources/recording.py)
    udp:[HOST:]PORT                 JointState-shaped JSON datagrams (binds 127.0.0.1)
    lsl:NAME                        Lab Streaming Layer inlet, by stream name or source_id
    serial:DEVICE                   CyberGlove over a serial port, 115200 8N1
    cyberglove-wifi:[HOST:]PORT     CyberGlove III Wi-Fi: we listen, the glove connects (49500)
    camera[:INDEX]                  a webcam (OpenCV device INDEX, default 0): hand keypoints
    video:PATH                      a video file, as the camera (sources/camera.py)

Any spec may end in ``?key=value&key=value`` options for its kind, e.g.
``synthetic:switch?sensors=18&realtime=0`` or ``serial:/dev/ttyUSB0?mode=poll&bits=16``.
Every error is one line naming what is wrong and what is valid.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from synergies.errors import FdmsError

SCENARIOS: tuple[str, ...] = ("grasps", "scissors", "switch", "spray", "pen")
DEFAULT_SCENARIO = "grasps"
DEFAULT_WIFI_PORT = 49500
LOOPBACK = "127.0.0.1"

KIND_SYNTAX: dict[str, str] = {
    "sliders": "sliders",
    "synthetic": "synthetic[:SCENARIO]",
    "recording": "recording:PATH",
    "udp": "udp:[HOST:]PORT",
    "lsl": "lsl:NAME",
    "serial": "serial:DEVICE",
    "cyberglove-wifi": "cyberglove-wifi:[HOST:]PORT",
    "camera": "camera[:INDEX]",
    "video": "video:PATH",
}
# What the camera and a video share: which hand, MediaPipe's model and threshold, a
# keypoint calibration file, the One-Euro filter on or off, the assumed field of view.
_CAMERA_OPTIONS = ("hand", "model", "hands", "confidence", "calibration", "filter", "fov")

# Options each kind accepts after "?"; values are checked by the source that uses them.
KIND_OPTIONS: dict[str, tuple[str, ...]] = {
    "sliders": (),
    "synthetic": ("sensors", "rate", "realtime", "seed", "noise", "invalid", "crosstalk", "pose"),
    "recording": ("speed", "loop"),
    "udp": (),
    "lsl": ("timeout",),
    "serial": ("mode", "bits", "timestamp", "status", "rate", "sensors", "protocol", "full_scale"),
    "cyberglove-wifi": (
        "mode",
        "bits",
        "timestamp",
        "status",
        "rate",
        "sensors",
        "protocol",
        "full_scale",
    ),
    "camera": (*_CAMERA_OPTIONS, "width", "height"),
    "video": (*_CAMERA_OPTIONS, "realtime", "loop"),
}


class SourceSpecError(FdmsError):
    """A source string does not follow the shared syntax."""


def _valid_kinds() -> str:
    return ", ".join(KIND_SYNTAX.values())


@dataclass(frozen=True)
class SourceSpec:
    """One parsed source: ``kind`` plus what that kind needs."""

    kind: str
    target: str = ""  # scenario, path, LSL name or serial device
    host: str = ""
    port: int = 0
    options: dict[str, str] = field(default_factory=dict, compare=False)
    text: str = ""

    @property
    def is_stream(self) -> bool:
        """False for ``sliders``, which the dashboard drives itself."""
        return self.kind != "sliders"

    def option(self, key: str, default: str) -> str:
        return self.options.get(key, default)

    def __str__(self) -> str:
        return self.text or self.kind


def _parse_port(text: str, spec: str) -> int:
    if not text.isascii() or not text.isdigit():
        raise SourceSpecError(f"bad port {text!r} in {spec!r}; expected an integer 0..65535")
    port = int(text)
    if not 0 <= port <= 65535:
        raise SourceSpecError(f"port {port} out of range in {spec!r}; expected 0..65535")
    return port


def _parse_host_port(rest: str, spec: str, default_port: int | None) -> tuple[str, int]:
    """``[HOST:]PORT`` with IPv6 hosts in brackets (``[::1]:9000``)."""
    if rest.startswith("["):
        close = rest.find("]")
        if close < 0:
            raise SourceSpecError(f"unclosed '[' in host of {spec!r}")
        host, after = rest[1:close], rest[close + 1 :]
        if after and not after.startswith(":"):
            raise SourceSpecError(f"expected ':PORT' after ']' in {spec!r}")
        port_text = after[1:]
    elif ":" in rest:
        host, port_text = rest.rsplit(":", 1)
    elif rest and not rest.isdigit():
        host, port_text = rest, ""
    else:
        host, port_text = "", rest
    if not port_text:
        if default_port is None:
            raise SourceSpecError(f"missing port in {spec!r}; expected [HOST:]PORT")
        port = default_port
    else:
        port = _parse_port(port_text, spec)
    host = host or LOOPBACK
    if any(c.isspace() for c in host) or "/" in host:
        raise SourceSpecError(f"bad host {host!r} in {spec!r}")
    return host, port


def _parse_options(text: str, kind: str, spec: str) -> dict[str, str]:
    options: dict[str, str] = {}
    valid = KIND_OPTIONS[kind]
    for item in text.split("&"):
        if not item:
            continue
        key, sep, value = item.partition("=")
        if not sep or not key:
            raise SourceSpecError(f"bad option {item!r} in {spec!r}; expected key=value")
        if key not in valid:
            shown = ", ".join(valid) if valid else "none"
            raise SourceSpecError(f"unknown option {key!r} for {kind} source; valid: {shown}")
        options[key] = value
    return options


def parse_source_spec(text: str) -> SourceSpec:
    """Parse ``synthetic:switch``, ``udp:9000``, ``lsl:CyberGlove``, ... (see module doc)."""
    if not isinstance(text, str):
        raise SourceSpecError(f"source must be a string, got {type(text).__name__}")
    spec = text.strip()
    if not spec:
        raise SourceSpecError(f"empty source; valid: {_valid_kinds()}")
    body, _, opt_text = spec.rpartition("?") if "?" in spec else (spec, "", "")
    kind, _, rest = body.partition(":")
    kind = kind.lower()
    if kind not in KIND_SYNTAX:
        raise SourceSpecError(f"unknown source kind {kind!r}; valid: {_valid_kinds()}")
    options = _parse_options(opt_text, kind, spec)
    if any(ord(c) < 32 for c in rest):
        raise SourceSpecError(f"control character in source {spec!r}")

    if kind == "sliders":
        if rest:
            raise SourceSpecError(f"'sliders' takes no argument, got {spec!r}")
        return SourceSpec("sliders", options=options, text=spec)
    if kind == "synthetic":
        scenario = rest.lower() or DEFAULT_SCENARIO
        if scenario not in SCENARIOS:
            raise SourceSpecError(
                f"unknown synthetic scenario {scenario!r}; valid: {', '.join(SCENARIOS)}"
            )
        return SourceSpec("synthetic", target=scenario, options=options, text=spec)
    if kind == "camera":
        index = rest or "0"
        if not index.isascii() or not index.isdigit() or int(index) > 63:
            raise SourceSpecError(
                f"bad camera index {rest!r} in {spec!r}; expected camera[:INDEX], 0..63"
            )
        return SourceSpec("camera", target=str(int(index)), options=options, text=spec)
    if kind in ("recording", "serial", "video"):
        if not rest:
            raise SourceSpecError(f"missing argument; expected {KIND_SYNTAX[kind]}")
        return SourceSpec(kind, target=rest, options=options, text=spec)
    if kind == "lsl":
        if not rest or not rest.strip():
            raise SourceSpecError("missing stream name; expected lsl:NAME")
        if "'" in rest or '"' in rest:
            raise SourceSpecError(f"LSL name must not contain quotes: {rest!r}")
        return SourceSpec("lsl", target=rest, options=options, text=spec)
    if kind == "udp":
        host, port = _parse_host_port(rest, spec, default_port=None)
        return SourceSpec("udp", host=host, port=port, options=options, text=spec)
    host, port = _parse_host_port(rest, spec, default_port=DEFAULT_WIFI_PORT)
    return SourceSpec("cyberglove-wifi", host=host, port=port, options=options, text=spec)


def option_int(
    spec: SourceSpec,
    key: str,
    default: int,
    valid: tuple[int, ...] = (),
    *,
    lo: int | None = None,
    hi: int | None = None,
) -> int:
    """An integer option: one of ``valid`` if given, else within ``lo..hi``."""
    raw = spec.options.get(key)
    if raw is None:
        return default
    try:
        value = int(raw)
    except ValueError:
        raise SourceSpecError(f"option {key}={raw!r} of {spec.kind} must be an integer") from None
    if valid and value not in valid:
        raise SourceSpecError(
            f"option {key}={value} of {spec.kind}; valid: {', '.join(map(str, valid))}"
        )
    if (lo is not None and value < lo) or (hi is not None and value > hi):
        raise SourceSpecError(f"option {key}={value} of {spec.kind} out of range [{lo}, {hi}]")
    return value


def option_float(spec: SourceSpec, key: str, default: float, lo: float, hi: float) -> float:
    raw = spec.options.get(key)
    if raw is None:
        return default
    try:
        value = float(raw)
    except ValueError:
        raise SourceSpecError(f"option {key}={raw!r} of {spec.kind} must be a number") from None
    if not lo <= value <= hi:
        raise SourceSpecError(f"option {key}={raw} of {spec.kind} out of range [{lo}, {hi}]")
    return value


def option_bool(spec: SourceSpec, key: str, default: bool) -> bool:
    raw = spec.options.get(key)
    if raw is None:
        return default
    if raw.lower() in ("1", "true", "yes", "on"):
        return True
    if raw.lower() in ("0", "false", "no", "off"):
        return False
    raise SourceSpecError(f"option {key}={raw!r} of {spec.kind} must be 0 or 1")


def option_choice(spec: SourceSpec, key: str, default: str, valid: tuple[str, ...]) -> str:
    value = spec.options.get(key, default)
    if value not in valid:
        raise SourceSpecError(f"option {key}={value!r} of {spec.kind}; valid: {', '.join(valid)}")
    return value
