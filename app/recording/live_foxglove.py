"""The live Foxglove view: a recording's channels, published as they happen.

``fdms serve --foxglove [[HOST:]PORT]`` and ``fdms project --out foxglove:[HOST:]PORT``
start the ``foxglove-sdk`` websocket server (``pip install -e .[foxglove]``) on
127.0.0.1:8765 unless told otherwise. In Foxglove, *Open connection* -> *Foxglove
WebSocket* -> ``ws://127.0.0.1:8765`` then shows the hand in 3D, plots and raw
messages during teleoperation. The SDK speaks the Foxglove WebSocket protocol under
the subprotocol ``foxglove.sdk.v1`` (the same messages as ``foxglove.websocket.v1``).

``FoxgloveLive`` is a ``ChannelFeed``, like the recorder: the same channels
(``schemas.SCHEMAS``: JSON with the recording's JSON Schemas, Foxglove's own
``foxglove.PoseInFrame`` / ``FrameTransforms`` / ``SceneUpdate`` layouts on /arm/pose,
/tf and /scene), the same payloads, the same bytes (``writer.encode_payload``), so a
Foxglove layout made on a recording works live. Every channel is advertised from the
start, like a recording holds every channel. Live, an event's ``t`` and the ``order``
of the ``fdms.*`` payloads count from when the server started; attachments (a
calibration, a map) have no channel and are not sent. /scene is sent once, and again
whenever a client subscribes to it (the protocol has no latched messages); /events
starts, for the first viewer after nobody watched, with the current synergy state.

It never makes the live loop wait: the live loop only queues (``ChannelFeed``); the
feed's thread builds and encodes the messages and hands each to the SDK, whose ``log``
(foxglove-sdk 0.30, read in its source) copies it into each subscribed client's queue
of ``BACKLOG`` messages with a non-blocking send, dropping the oldest when the queue is
full; sockets are written by the SDK's own threads. That copy holds the GIL, so it
costs in proportion to the clients: a 6 kB message took 0.9 us (p50) with no client,
2.3 us with one that never reads, 36 us with 21 (and 50 000 such logs to a stalled
client 0.18 s in all); ``bench/foxglove_live.py`` measures the live loop itself. With
no client subscribed nothing is built. If the thread falls behind, at most
``max_queued`` objects wait and newer ones are dropped (counted in ``dropped``).

Read only: the server is started with no capabilities, so a client cannot publish,
call services or get or set parameters (the SDK answers each with an error status;
``tests/test_foxglove_live.py``). See docs/security.md for who can connect.
"""

from __future__ import annotations

import logging
import threading
import time
from typing import Any

from app.mcapfile.schemas import MESSAGE_ENCODING, SCENE, SCHEMA_ENCODING, TOPICS, topic_schema
from app.mcapfile.writer import encode_payload
from app.recording.feed import ChannelFeed
from app.recording.live import PipelineTap
from app.streams.exposure import is_loopback_host
from app.streams.spec import LOOPBACK, SourceSpecError, _parse_host_port
from synergies.errors import FdmsError, FdmsRuntimeError

DEFAULT_PORT = 8765
SYNTAX = "foxglove:[HOST:]PORT"
INSTALL_HINT = "pip install -e .[foxglove]"
BACKLOG = 256  # messages per client (~2.5 s of every channel); the SDK drops the oldest
SERVER_NAME = "fdms-teleop"


class FoxgloveUnavailableError(FdmsError):
    """The ``foxglove-sdk`` package (the ``[foxglove]`` extra) is not installed."""


def import_sdk() -> Any:
    try:
        import foxglove
        import foxglove.websocket
    except ImportError:
        raise FoxgloveUnavailableError(
            f"the live Foxglove view needs the foxglove-sdk package: {INSTALL_HINT}"
        ) from None
    # The SDK logs every failed send to a client that went away (one line per queued
    # message: hundreds for one reset connection) and every malformed client message
    # through Python logging, which would flood the operator's terminal at a client's
    # will. Unless the user configured the "foxglove" logger, only CRITICAL passes;
    # a bind failure is an exception, not a log line, so nothing we report is lost.
    sdk_logger = logging.getLogger("foxglove")
    if sdk_logger.level == logging.NOTSET:
        sdk_logger.setLevel(logging.CRITICAL)
    return foxglove


def parse_address(text: str, spec: str) -> tuple[str, int]:
    """``[HOST:]PORT`` (IPv6 in brackets), part of ``spec`` (named in errors); the host
    defaults to 127.0.0.1, the port to 8765."""
    try:
        return _parse_host_port(text, spec, default_port=DEFAULT_PORT)
    except SourceSpecError as err:
        raise FdmsError(str(err)) from None


def output_address(text: str) -> tuple[str, int] | None:
    """The address of an ``fdms project --out foxglove:[HOST:]PORT``; None for another output."""
    kind, sep, rest = text.partition(":")
    if kind != "foxglove":
        return None
    return parse_address(rest, text)


def exposure_warning(host: str, port: int) -> str | None:
    """The warning for a Foxglove server reachable from other machines, or None."""
    if is_loopback_host(host):
        return None
    return (
        f"warning: the Foxglove view listens on {host}:{port}, reachable from other "
        "machines: anyone who can reach this port can watch the glove, the hand targets "
        "and the simulation, with no token and unencrypted. Use 127.0.0.1 to keep it local."
    )


class _Listener:
    """The SDK's server callbacks (``foxglove.websocket.ServerListener``): who watches."""

    def __init__(self, live: FoxgloveLive) -> None:
        self.live = live

    def on_subscribe(self, client: Any, channel: Any) -> None:
        self.live._subscribed(channel.topic, +1)

    def on_unsubscribe(self, client: Any, channel: Any) -> None:
        self.live._subscribed(channel.topic, -1)


class FoxgloveLive(ChannelFeed):
    """``start()`` binds and publishes until ``stop()``; feed it like a ``Recorder``."""

    max_queued = 500  # ~3 s of the dashboard's objects: a live view drops rather than lags
    thread_name = "fdms-foxglove"

    def __init__(
        self,
        host: str = LOOPBACK,
        port: int = DEFAULT_PORT,
        *,
        scene: str = "",
        wake_interval_s: float = 0.02,
    ) -> None:
        super().__init__(wake_interval_s=wake_interval_s)
        self.host, self.port, self.scene = host, port, scene
        self._server: Any = None
        self._context: Any = None
        self._channels: dict[str, Any] = {}
        self._watch_lock = threading.Lock()
        self._subscriptions = 0  # over all clients and channels
        self._skip_idle = False  # once the scene is queued: build nothing while unwatched
        self._scene_message: bytes | None = None
        self._resend_scene = threading.Event()  # a client subscribed to /scene

    # -- lifecycle ----------------------------------------------------------------------
    def start(self) -> int:
        """Bind and advertise every channel; returns the bound port. A busy port or an
        unusable host is ``FdmsRuntimeError`` (exit 1), a missing SDK ``FdmsError``."""
        foxglove = import_sdk()
        # Our own context (channels never mix with another server's), kept alive: the
        # server stops seeing channels whose context was garbage-collected.
        self._context = context = foxglove.Context()
        for topic in TOPICS:
            spec = topic_schema(topic)
            schema = foxglove.Schema(name=spec.name, encoding=SCHEMA_ENCODING, data=spec.encoded)
            self._channels[topic] = foxglove.Channel(
                topic, schema=schema, message_encoding=MESSAGE_ENCODING, context=context
            )
        try:
            server = foxglove.start_server(
                name=SERVER_NAME,
                host=self.host,
                port=self.port,
                capabilities=[],  # read only: no client publish, services or parameters
                server_listener=_Listener(self),
                context=context,
                message_backlog_size=BACKLOG,
            )
        except RuntimeError as err:  # FoxgloveError: Failed to bind port: ...
            self._close_channels()
            detail = str(err).removeprefix("FoxgloveError: ")
            raise FdmsRuntimeError(
                f"cannot start the Foxglove view on {self.host}:{self.port}: {detail}"
            ) from None
        self._server = server
        self.port = server.port
        started = time.time_ns()
        with self._lock:
            self._begin(started)
        self._describe_scene(self.scene, started)
        self._skip_idle = True
        return self.port

    def stop(self) -> None:
        self._end()
        server, self._server = self._server, None
        if server is not None:
            server.stop()
        self._close_channels()
        self._context = None

    def _close_channels(self) -> None:
        channels, self._channels = self._channels, {}
        for channel in channels.values():
            channel.close()

    @property
    def url(self) -> str:
        shown = f"[{self.host}]" if ":" in self.host else self.host
        return f"ws://{shown}:{self.port}"

    @property
    def app_url(self) -> str | None:
        """A link that opens this server in Foxglove's web app (computed, no network)."""
        server = self._server
        return None if server is None else server.app_url()

    @property
    def watched(self) -> bool:
        """At least one client is subscribed to at least one channel."""
        return self._subscriptions > 0

    @property
    def dropped(self) -> int:
        return self._dropped

    @property
    def messages(self) -> int:
        return self._messages

    # -- watching -----------------------------------------------------------------------
    def _subscribed(self, topic: str, change: int) -> None:
        with self._watch_lock:
            first = self._subscriptions == 0 and change > 0
            self._subscriptions = max(self._subscriptions + change, 0)
        if first:
            # The first viewer after an idle spell: the next step starts /events with
            # the switcher's current state, as a recording starts with it.
            self.pipeline_tap = PipelineTap()
        if topic == SCENE and change > 0:
            self._resend_scene.set()  # on the feed's thread, after the SDK has added it

    def _put(self, convert: Any, obj: Any, log_ns: int | None = None) -> None:
        if self._skip_idle and not self._subscriptions:
            return  # nobody watches: the live loop hands over nothing, the thread builds nothing
        super()._put(convert, obj, log_ns)

    # -- the feed's thread --------------------------------------------------------------
    def _emit(self, topic: str, payload: dict[str, Any], log_ns: int) -> None:
        data = encode_payload(payload)
        if topic == SCENE:
            self._scene_message = data
        self._log(topic, data, log_ns)

    def _after_batch(self, stopping: bool) -> None:
        if self._resend_scene.is_set():
            self._resend_scene.clear()
            if self._scene_message is not None:
                self._log(SCENE, self._scene_message, time.time_ns())

    def _log(self, topic: str, data: bytes, log_ns: int) -> None:
        try:
            self._channels[topic].log(data, log_time=log_ns)
        except Exception as err:  # the view must never end the session
            self._dropped += 1
            self.last_problem = f"not sent on {topic}: {type(err).__name__}: {err}"
