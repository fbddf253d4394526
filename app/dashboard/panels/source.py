"""Source panel: sliders, the synthetic glove, a recording or a live glove; play/pause;
live rate, dropped-sample counters, latency and the stream-lost flag. With a camera (or
a video) source: its last frame, small, with the hand's landmarks drawn, and the
detection score, at most 10 frames a second (the source's ``preview``).

Opening a source goes through ``app.streams.registry.open_source``; a kind that is not
available (not landed, no device) is refused there with a one-line message, which this
panel shows as a notification.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import viser

from app.dashboard.core_views import SourceView
from app.dashboard.tab import ClientSession, set_content, set_visible
from app.streams.spec import SCENARIOS

# Live inputs offered with their usual defaults; "Custom" takes any spec.
LIVE_EXAMPLES: tuple[str, ...] = (
    "udp:9000",
    "lsl:CyberGlove",
    "serial:/dev/ttyUSB0",
    "cyberglove-wifi:49500",
    "camera:0",
)


def source_choices(recordings_dir: Path, current: str) -> list[str]:
    choices = ["sliders", *(f"synthetic:{s}" for s in SCENARIOS)]
    if recordings_dir.is_dir():
        choices += [f"recording:{p}" for p in sorted(recordings_dir.glob("*.mcap"))]
    choices += list(LIVE_EXAMPLES)
    if current not in choices:
        choices.append(current)
    return choices


def stats_text(view: SourceView) -> str:
    """The live line under the source picker."""
    if not view.is_stream:
        return "Source: **sliders** (the PC sliders drive the hand)."
    if view.error:
        return f"**Source stopped:** {view.error}"
    stats = view.stats
    if stats is None:
        return "Opening…"
    drops = {**stats.dropped}
    for reason, n in view.pipeline_drops.items():
        drops[reason] = drops.get(reason, 0) + n
    dropped = sum(drops.values())
    synthetic = view.spec.startswith("synthetic")
    reasons = ", ".join(
        # The synthetic glove sends invalid bytes on purpose, as a real one can.
        f"{k} {v}{' (injected by the simulated glove)' if synthetic and k == 'invalid_byte' else ''}"
        for k, v in sorted(drops.items())
        if v
    )
    state = stream_state(view)
    latency = view.latency_ms.get("p50")
    latency_text = (
        f"latency p50 {latency:.2f} ms · p99 {view.latency_ms.get('p99') or 0:.2f} ms"
        if latency is not None
        else "latency -"
    )
    return (
        f"{state} · {stats.rate_hz:.0f} Hz  \n"
        f"received {stats.received} · dropped {dropped} ({reasons or 'none'})  \n"
        f"{latency_text}"
    )


def stream_state(view: SourceView) -> str:
    """``● live`` only while samples arrive; else why none do."""
    stats = view.stats
    assert stats is not None
    if view.paused:
        return "⏸ paused"
    if stats.status == "replay ended":
        return "■ replay ended (Play starts it again)"
    if stats.lost:
        return "**⚠ STREAM LOST, holding**"
    return "● live" if stats.rate_hz > 0 else "○ waiting for samples"


class SourcePanel:
    def __init__(self, session: ClientSession) -> None:
        self.session = session
        core = session.core
        gui = session.gui
        self._recordings_dir = session.services.recordings_dir
        with gui.add_folder("Source"):
            self.gui_source = gui.add_dropdown(
                "Source", source_choices(self._recordings_dir, str(core.source_spec))
            )
            self.gui_custom = gui.add_text(
                "Custom", initial_value="", hint="any source spec, e.g. udp:127.0.0.1:9001"
            )
            self.gui_open = gui.add_button("Open custom source", icon=viser.Icon.PLUG)
            self.gui_play = gui.add_button_group("Stream", ("▶ Play", "⏸ Pause"))
            self.gui_stats = gui.add_markdown("")
            # A camera's frame: made once, shown while the source has a preview.
            self.gui_camera = gui.add_image(
                np.zeros((18, 24, 3), dtype=np.uint8), label="Camera", visible=False
            )
            self.gui_camera_text = gui.add_markdown("", visible=False)
            self._camera_shown: object = None
            self.gui_ghost = gui.add_checkbox(
                "Ghost hand", initial_value=True, hint="translucent hand at the unprojected input"
            )

        @self.gui_source.on_update
        def _(event: viser.GuiEvent) -> None:
            if not session.accepts(event):
                return
            spec = session.sent_value(event)
            if spec != str(core.source_spec):
                session.run_action(lambda: session.open_source(spec))

        @self.gui_open.on_click
        def _(event: viser.GuiEvent) -> None:
            if session.accepts(event) and self.gui_custom.value.strip():
                spec = self.gui_custom.value.strip()
                session.run_action(lambda: session.open_source(spec))

        @self.gui_play.on_click
        def _(event: viser.GuiEvent) -> None:
            paused = session.clicked(event).startswith("⏸")
            if session.accepts(event):
                session.run_action(lambda: core.set_paused(paused))

        @self.gui_ghost.on_update
        def _(event: viser.GuiEvent) -> None:
            if session.accepts(event):
                wanted = bool(session.sent_value(event))
                session.run_action(lambda: session.services.set_ghost(wanted))

        self.refresh()

    def refresh(self) -> None:
        core = self.session.core
        current = str(core.source_spec)
        options = source_choices(self._recordings_dir, current)
        if tuple(options) != tuple(self.gui_source.options):
            self.gui_source.options = options
        self.gui_source.value = current
        self.gui_ghost.value = self.session.services.ghost_visible()
        self._show_stats(fresh=True)  # after an action: the line as it is now
        self._refresh_camera()

    def refresh_live(self) -> None:
        self._show_stats()
        self._refresh_camera()

    def _show_stats(self, fresh: bool = False) -> None:
        # The same line in every tab: made once per panel tick for all of them.
        shared = self.session.services.shared
        set_content(self.gui_stats, shared.get("source", self._stats_text, fresh=fresh))

    def _stats_text(self) -> str:
        opener = self.session.services.opener
        opening = opener.opening if opener is not None else None
        # One view per panel tick for all tabs: its latency percentiles sort 10k samples.
        view = self.session.services.source_view or self.session.core.source_view
        return f"Opening **{opening}**…" if opening else stats_text(view())

    def _refresh_camera(self) -> None:
        """The camera's latest preview, sent only when it is a new one (<= 10 fps)."""
        preview = getattr(self.session.core.source, "preview", None)
        shown = preview is not None
        set_visible(self.gui_camera, shown)
        set_visible(self.gui_camera_text, shown)
        if preview is None or preview is self._camera_shown:
            return
        self._camera_shown = preview
        self.gui_camera.image = preview.image
        score = (
            f"hand found, score **{preview.confidence:.2f}**"
            if preview.confidence is not None
            else "**no hand in view**, holding"
        )
        extra = f" · {preview.hands} hands, following one" if preview.hands > 1 else ""
        set_content(self.gui_camera_text, f"Camera: {score}{extra}")

    def set_enabled(self, enabled: bool) -> None:
        streaming = self.session.core.source_spec.is_stream
        self.gui_source.disabled = not enabled
        self.gui_source.hint = None if enabled else "view only: take control to change the source"
        self.gui_custom.disabled = not enabled
        self.gui_open.disabled = not enabled
        # viser button groups cannot be disabled: a viewer does not get them at all.
        self.gui_play.visible = enabled and streaming
        self.gui_ghost.disabled = not enabled
