"""Spec options shared by the two CyberGlove drivers (serial and Wi-Fi)."""

from __future__ import annotations

from app.streams.cyberglove.session import GloveOptions
from app.streams.spec import SourceSpec, option_bool, option_choice, option_float, option_int


def glove_options(spec: SourceSpec) -> GloveOptions:
    return GloveOptions(
        mode=option_choice(spec, "mode", "stream", ("stream", "poll")),
        sixteen_bit=option_int(spec, "bits", 8, (8, 16)) == 16,
        timestamp=option_bool(spec, "timestamp", False),
        status=option_bool(spec, "status", False),
        poll_rate_hz=option_float(spec, "rate", 100.0, 0.0, 10000.0),
    )


RECONNECT_DELAY_S = 0.25
