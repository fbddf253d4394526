"""Presets panel: save the synergy choice (synergy, unit, PCs, source) as
``presets/NAME.yaml`` and load one back (``app.dashboard.presets`` checks the file).

Loading checks everything first — the file, the synergy, its PC count, the source (a
recording only from the recordings directories) — and only then applies it, so a bad
preset is one line in this tab and changes nothing. Both are the controller's: loading
changes the shared hand, saving writes on the server."""

from __future__ import annotations

import viser

from app.dashboard.core import BY_PHASE
from app.dashboard.opener import tab_source
from app.dashboard.presets import Preset, PresetError, list_presets, load_preset, save_preset
from app.dashboard.tab import ClientSession, set_content

NO_PRESETS = "(no presets yet)"


class PresetsPanel:
    def __init__(self, session: ClientSession) -> None:
        self.session = session
        self.directory = session.services.presets_dir
        gui = session.gui
        self._enabled = False
        self._ticks = 0
        with gui.add_folder("Presets"):
            gui.add_markdown(
                f"Synergy, unit (M/F), PCs and source, as `{self.directory}/NAME.yaml`."
            )
            self.gui_name = gui.add_text(
                "Name", initial_value="my-preset", hint="letters, digits, . _ -"
            )
            self.gui_save = gui.add_button("Save preset", icon=viser.Icon.DEVICE_FLOPPY)
            self.gui_presets = gui.add_dropdown("Presets", (NO_PRESETS,))
            self.gui_load = gui.add_button("Load preset", icon=viser.Icon.FOLDER_OPEN)
            self.gui_status = gui.add_markdown("")

        @self.gui_save.on_click
        def _(event: viser.GuiEvent) -> None:
            if session.accepts(event):
                session.run_action(self._save)

        @self.gui_load.on_click
        def _(event: viser.GuiEvent) -> None:
            if session.accepts(event) and self.gui_presets.value != NO_PRESETS:
                session.run_action(self._load)

        self.refresh()

    def _save(self) -> None:
        core = self.session.core
        preset = Preset(
            synergy=core.selection,
            unit=core.switcher.unit.code,
            pcs=int(core.switcher.pcs),
            source=str(core.source_spec),
        )
        path = save_preset(self.directory, self.gui_name.value, preset)
        self._say(f"Saved `{path.name}`: {core.switcher.status_line()}, source `{preset.source}`.")
        self.session.services.refresh_all()
        self.gui_presets.value = path.name.removesuffix(".yaml")

    def _load(self) -> None:
        session, core = self.session, self.session.core
        name = self.gui_presets.value
        preset = load_preset(self.directory, name, core.hand.fingers, core.hand.n_joints)
        # Everything is checked before anything changes.
        spec = tab_source(preset.source, session.services.recording_dirs)
        if preset.synergy not in core.synergy_choices():
            core.switcher.database.get(preset.synergy)  # unknown: one line
        if preset.synergy not in (BY_PHASE, "auto"):
            most = core.switcher.database.get(preset.synergy).max_pcs
            if preset.pcs > most:
                raise PresetError(f"presets/{name}.yaml: {preset.synergy} has at most {most} PCs")
        core.select_synergy(preset.synergy)
        if preset.synergy != BY_PHASE:  # by task phase: each step has its PC count
            core.set_pcs(preset.pcs)
        if str(spec) != str(core.source_spec):
            session.open_source(str(spec))
        self._say(f"Loaded `{name}.yaml`: {preset.synergy}, {preset.pcs} PCs, source `{spec}`.")

    def _say(self, text: str) -> None:
        set_content(self.gui_status, text)

    def refresh(self) -> None:
        names = list_presets(self.directory) or [NO_PRESETS]
        if tuple(names) != tuple(self.gui_presets.options):
            self.gui_presets.options = names
        self.set_enabled(self._enabled)

    def refresh_live(self) -> None:
        # A file put in the folder by hand shows up within two seconds.
        self._ticks += 1
        if not self._ticks % 20:
            self.refresh()

    def set_enabled(self, enabled: bool) -> None:
        self._enabled = enabled
        none = self.gui_presets.options == (NO_PRESETS,)
        for handle in (self.gui_name, self.gui_save, self.gui_presets):
            handle.disabled = not enabled
        self.gui_load.disabled = not enabled or none
        self.gui_load.hint = (
            "no presets yet: Save one first"
            if none
            else "view only: take control to load"
            if not enabled
            else "apply the chosen preset"
        )
