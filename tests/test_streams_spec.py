"""The shared source syntax and the registry that opens sources."""

from __future__ import annotations

import pytest

from app.mcapfile.errors import CorruptRecordingError
from app.streams import registry
from app.streams.base import QueueSource, StreamError
from app.streams.spec import KIND_SYNTAX, SourceSpecError, parse_source_spec


@pytest.mark.parametrize(
    "text, kind, target, host, port",
    [
        ("sliders", "sliders", "", "", 0),
        ("synthetic", "synthetic", "grasps", "", 0),
        ("synthetic:Switch", "synthetic", "switch", "", 0),
        ("recording:recordings/a:b.mcap", "recording", "recordings/a:b.mcap", "", 0),
        ("udp:9000", "udp", "", "127.0.0.1", 9000),
        ("udp:0.0.0.0:9000", "udp", "", "0.0.0.0", 9000),
        ("udp:[::1]:9000", "udp", "", "::1", 9000),
        ("lsl:CyberGlove III", "lsl", "CyberGlove III", "", 0),
        ("serial:/dev/ttyUSB0", "serial", "/dev/ttyUSB0", "", 0),
        ("cyberglove-wifi", "cyberglove-wifi", "", "127.0.0.1", 49500),
        ("cyberglove-wifi:50000", "cyberglove-wifi", "", "127.0.0.1", 50000),
        ("cyberglove-wifi:192.168.1.5:49500", "cyberglove-wifi", "", "192.168.1.5", 49500),
    ],
)
def test_valid_specs(text, kind, target, host, port):
    spec = parse_source_spec(text)
    assert (spec.kind, spec.target, spec.host, spec.port) == (kind, target, host, port)
    assert str(spec) == text
    assert spec.is_stream == (kind != "sliders")


def test_options_are_parsed_and_checked():
    spec = parse_source_spec("serial:/dev/ttyUSB0?mode=poll&bits=16")
    assert spec.target == "/dev/ttyUSB0" and spec.options == {"mode": "poll", "bits": "16"}
    assert parse_source_spec("synthetic?sensors=18").options == {"sensors": "18"}
    with pytest.raises(
        SourceSpecError, match="unknown option 'baud' for serial source; valid: mode"
    ):
        parse_source_spec("serial:/dev/x?baud=9600")
    with pytest.raises(SourceSpecError, match="sensors=17 of synthetic; valid: 18, 22"):
        registry.open_source("synthetic?sensors=17")


@pytest.mark.parametrize(
    "text, message",
    [
        ("", "empty source; valid: sliders, synthetic[:SCENARIO], recording:PATH"),
        ("tcp:9000", "unknown source kind 'tcp'; valid: sliders, synthetic[:SCENARIO]"),
        (
            "synthetic:dance",
            "unknown synthetic scenario 'dance'; valid: grasps, scissors, switch, spray, pen",
        ),
        ("udp", "missing port"),
        ("udp:70000", "out of range"),
        ("udp:abc:x", "bad port"),
        ("lsl:", "missing stream name"),
        ("lsl:a'b", "quotes"),
        ("serial:", "missing argument; expected serial:DEVICE"),
        ("sliders:3", "takes no argument"),
    ],
)
def test_bad_specs_say_what_is_valid(text, message):
    with pytest.raises(SourceSpecError, match=message.replace("[", r"\[").replace("]", r"\]")):
        parse_source_spec(text)


def test_recording_kind_is_a_source_of_app_streams_and_can_be_replaced(monkeypatch, tmp_path):
    monkeypatch.setattr(registry, "_FACTORIES", {})
    assert "recording" in registry.available_kinds()
    with pytest.raises(CorruptRecordingError, match="x.mcap"):  # the real replay source opened it
        registry.open_source(f"recording:{tmp_path}/x.mcap")

    class FakeReplay(QueueSource):
        def _run(self) -> None:
            self._stop.wait()

    opened = []
    registry.register_source_kind("recording", lambda spec: opened.append(spec) or FakeReplay("r"))
    source = registry.open_source(f"recording:{tmp_path}/x.mcap")
    source.close()
    assert opened[0].target == f"{tmp_path}/x.mcap"


def test_every_kind_is_a_module_of_app_streams_sources():
    import importlib

    for kind, target in registry._BUILTIN.items():
        module, _, func = target.partition(":")
        assert module.startswith("app.streams.sources."), kind
        assert callable(getattr(importlib.import_module(module), func)), kind
    assert set(registry._BUILTIN) == {k for k in KIND_SYNTAX if k != "sliders"}


def test_sliders_is_not_a_stream():
    with pytest.raises(StreamError, match="sliders"):
        registry.open_source("sliders")


def test_registry_does_not_import_app_recording():
    import ast
    import inspect

    tree = ast.parse(inspect.getsource(registry))
    imported = [n.module for n in ast.walk(tree) if isinstance(n, ast.ImportFrom)]
    imported += [a.name for n in ast.walk(tree) if isinstance(n, ast.Import) for a in n.names]
    assert not any(m and m.startswith("app.recording") for m in imported)


@pytest.mark.parametrize(
    "spec, message",
    [
        ("synthetic:grasps?seed=-1", "option seed=-1 of synthetic out of range [0, 4294967295]"),
        ("synthetic:grasps?seed=" + "9" * 30, "out of range [0, 4294967295]"),
        ("camera:0?width=8", "option width=8 of camera out of range [16, 3840]"),
        ("camera:0?height=99999", "option height=99999 of camera out of range [16, 2160]"),
    ],
)
def test_integer_options_out_of_range_exit_2_with_one_line(spec, message):
    from fdms_cli import run_fdms

    result = run_fdms("project", "--source", spec, "--seconds", "0.2", timeout=120)
    assert result.returncode == 2, result.stderr
    assert result.stderr == f"fdms project: error: {message}\n" or (
        result.stderr.count("\n") == 1 and message in result.stderr
    ), result.stderr


def test_a_valid_seed_still_opens_and_serve_refuses_a_negative_one():
    from fdms_cli import run_fdms

    source = registry.open_source("synthetic:grasps?seed=4294967295&realtime=0")
    try:
        assert source.read(timeout=10.0) is not None
    finally:
        source.close()
    served = run_fdms("serve", "--port", "0", "--source", "synthetic:grasps?seed=-1", timeout=120)
    assert served.returncode == 2 and "Traceback" not in served.stderr
    assert served.stderr.strip().endswith(
        "option seed=-1 of synthetic out of range [0, 4294967295]"
    )
