"""Recording panel: Record/Stop (crash-safe MCAP via ``app.recording.Recorder``), the
sessions in ``recordings/``, replay or download one, upload one to replay.

Any tab may pick a session and download it (that changes nothing); only a listed
session, inside the recordings directory, a regular file under the size cap, is sent,
one download per tab at a time, part by part as the tab takes them.
Uploads are the controller's: streamed to disk by ``app.dashboard.uploads``, then
validated and stored under a new name (``app.recording.listing.store_upload``)."""

from __future__ import annotations

from pathlib import Path

import viser

from app.dashboard.tab import ClientSession, set_content, set_visible
from synergies.errors import FdmsError

NO_SESSIONS = "(no recordings yet)"


class RecordingPanel:
    def __init__(self, session: ClientSession) -> None:
        self.session = session
        self.recorder = session.services.recorder
        self.directory = session.services.recordings_dir
        self._enabled = False
        gui = session.gui
        with gui.add_folder("Recording"):  # its own tab: open
            self.gui_record = gui.add_button("Record", icon=viser.Icon.PLAYER_RECORD, color="red")
            self.gui_stop = gui.add_button(
                "Stop recording", icon=viser.Icon.PLAYER_STOP, visible=False
            )
            self.gui_status = gui.add_markdown("")
            self.gui_sessions = session.view_control(gui.add_dropdown("Sessions", (NO_SESSIONS,)))
            self.gui_replay = gui.add_button("Replay session", icon=viser.Icon.PLAYER_PLAY)
            self.gui_why = gui.add_markdown("")
            self.gui_download = session.view_control(
                gui.add_button("Download session", icon=viser.Icon.DOWNLOAD)
            )
            self.gui_upload = gui.add_upload_button(
                "Upload .mcap", icon=viser.Icon.UPLOAD, mime_type="*/*"
            )

        @self.gui_record.on_click
        def _(event: viser.GuiEvent) -> None:
            if session.accepts(event):
                session.run_action(self._start)

        @self.gui_stop.on_click
        def _(event: viser.GuiEvent) -> None:
            if session.accepts(event):
                session.run_action(self._stop)

        @self.gui_replay.on_click
        def _(event: viser.GuiEvent) -> None:
            if session.accepts(event) and self.gui_sessions.value != NO_SESSIONS:
                path = self.directory / self.gui_sessions.value
                session.run_action(lambda: session.open_source(f"recording:{path}"))

        @self.gui_download.on_click
        def _(event: viser.GuiEvent) -> None:
            # Downloading changes nothing: any tab may download.
            if event.client_id is not None and self.gui_sessions.value != NO_SESSIONS:
                session.run_action(self._download)

        session.on_upload_file(self.gui_upload, self._store_upload)
        self.refresh()

    def _start(self) -> None:
        from app.mcapfile.metadata import SessionInfo

        core = self.session.core
        sim = self.session.services.sim
        inputs = self.session.services.inputs
        info = SessionInfo(
            name="session",
            source=str(core.source_spec),
            scene=sim.scene + inputs.scene_suffix,
            synergy=core.switcher.active.name,
            pcs=core.switcher.pcs,
            database=inputs.database,
            extra=inputs.session_extra,
        )
        self.recorder.start(None, info, directory=self.directory)
        self.recorder.record_event(
            "source_change", text=str(core.source_spec), source=str(core.source_spec)
        )
        self.session.services.refresh_all()

    def _stop(self) -> None:
        status = self.recorder.stop()
        self.session.notify("Recording saved", status.text)
        self.session.services.refresh_all()

    def _download(self) -> None:
        from app.recording.listing import open_listed_session

        name = self.gui_sessions.value
        limit = self.session.services.max_file_bytes
        # Part by part, one download per tab, within a budget for all tabs
        # (app.dashboard.viser_downloads): a tab that does not read holds two parts.
        self.session.services.downloads.send(
            self.session.client, name, lambda: open_listed_session(self.directory, name, limit)
        )

    def _store_upload(self, received: Path, filename: str) -> None:
        """``received``: the streamed upload, a temporary file in the recordings dir."""
        from app.recording.listing import store_upload

        if not self.session.is_controller():
            raise FdmsError("view only: take control to upload")
        if not filename.lower().endswith(".mcap"):
            raise FdmsError(f"{filename[:80]!r}: not an .mcap recording")
        stored = store_upload(received, filename, self.directory)
        self.session.notify("Uploaded", f"{stored.name}: choose it in Sessions to replay")
        self.session.services.refresh_all()

    def _session_files(self) -> list[str]:
        if not self.directory.is_dir():
            return []
        paths = sorted(self.directory.glob("*.mcap"), reverse=True)
        return [p.name for p in paths if not p.name.startswith(".")]

    def refresh(self) -> None:
        names = self._session_files() or [NO_SESSIONS]
        if tuple(names) != tuple(self.gui_sessions.options):
            self.gui_sessions.options = names
        self.set_enabled(self._enabled)  # Replay / Download follow the list
        self.refresh_live()

    def refresh_live(self) -> None:
        status = self.recorder.status
        set_content(self.gui_status, status.text)
        set_visible(self.gui_record, not status.recording)
        set_visible(self.gui_stop, status.recording)

    def set_enabled(self, enabled: bool) -> None:
        self._enabled = enabled
        for handle in (self.gui_record, self.gui_stop, self.gui_upload):
            handle.disabled = not enabled
        none = self.gui_sessions.options == (NO_SESSIONS,)
        self.gui_replay.disabled = not enabled or none
        self.gui_download.disabled = none
        why = (
            "no recordings yet: Record one, or upload an .mcap"
            if none
            else "view only: take control to replay"
            if not enabled
            else "replay the chosen session from its start, the scene as it was then"
        )
        self.gui_replay.hint = why
        self.gui_download.hint = "no recordings yet" if none else "download the chosen session"
        set_content(self.gui_why, f"Replay: {why}." if none or not enabled else "")
