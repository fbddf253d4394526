"""Which listeners are reachable from other machines, and the warning to print for them.

The dashboard warns when ``--host`` is not loopback; a glove input or an output that
listens off loopback is the same exposure (anyone on the network can feed the hand
targets, or read them), so it gets the same kind of warning.
"""

from __future__ import annotations

import ipaddress
import socket
import sys

from app.streams.spec import SourceSpec
from synergies.errors import FdmsError

LISTENING_SOURCE_KINDS = ("udp", "cyberglove-wifi")


def is_loopback_host(host: str) -> bool:
    """True when ``host`` only accepts connections from this machine."""
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        pass
    try:
        infos = socket.getaddrinfo(host, None)
    except (socket.gaierror, UnicodeError, ValueError):
        return False
    return bool(infos) and all(ipaddress.ip_address(info[4][0]).is_loopback for info in infos)


def source_exposure_warning(spec: SourceSpec) -> str | None:
    """The warning for an input that listens off loopback, or None."""
    if spec.kind not in LISTENING_SOURCE_KINDS or is_loopback_host(spec.host):
        return None
    return (
        f"warning: source {spec} listens on {spec.host}:{spec.port}; anyone who can reach "
        "this port can send glove data that moves the hand. Use 127.0.0.1 to keep it local."
    )


def output_exposure_warning(text: str) -> str | None:
    """The warning for an output that listens, or None (UDP and JSONL only send, and a
    malformed one is refused when it is opened)."""
    from app.streams.outputs import parse_output  # the pipeline's module: import on use

    try:
        spec = parse_output(text)
    except FdmsError:
        return None
    if spec.kind != "lsl":
        return None
    names = " and ".join(repr(name) for name in spec.lsl_names)
    if len(spec.lsl_names) == 1:
        what, streams = "is an LSL outlet, which listens", "stream"
    else:
        what, streams = "opens LSL outlets, which listen", "streams"
    return (
        f"warning: output {text} {what} on every network interface: any machine on the "
        f"network can discover and read {streams} {names}."
    )


def print_warning(warning: str | None) -> None:
    if warning:
        print(warning, file=sys.stderr)
