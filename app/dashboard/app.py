"""The dashboard as an object: ``Dashboard(config).start()`` -> port, ``.stop()``.

It wires the stages together: the simulation (own physics thread), the teleop core
(switcher + source + pipeline), the scene sync, the ghost hand, the arm IK worker, the
recorder, the control lock and one GUI session per browser tab. The live loop is two
threads: the control loop projects each glove sample as it arrives (the sliders at
100 Hz), the view loop sends the scene at 60 Hz and live panel values at 10 Hz.
Every thread it starts is joined by ``stop()``.
"""

from __future__ import annotations

import gc
import threading
import time

import viser

from app.dashboard import viser_guard
from app.dashboard.arm import ArmDriver
from app.dashboard.camera import front_view
from app.dashboard.config import DashboardConfig
from app.dashboard.control import ControlLock, ControlState
from app.dashboard.core import BY_PHASE, TeleopCore
from app.dashboard.core_views import SourceView
from app.dashboard.gate import MessageGate
from app.dashboard.ghost import GhostHand
from app.dashboard.ghost_feed import GhostFeed
from app.dashboard.grasp import GraspMonitor
from app.dashboard.loops import LoopThread, next_due
from app.dashboard.opener import SourceOpener
from app.dashboard.panels.arm import ArmPanel
from app.dashboard.panels.control import ControlPanel
from app.dashboard.panels.coordinates import CoordinatesPanel
from app.dashboard.panels.grasp import GraspPanel
from app.dashboard.panels.help import HelpPanel
from app.dashboard.panels.overview import OverviewPanel
from app.dashboard.panels.plots import PlotsPanel
from app.dashboard.panels.presets import PresetsPanel
from app.dashboard.panels.recording import RecordingPanel
from app.dashboard.panels.source import SourcePanel
from app.dashboard.panels.synergy import SynergyPanel
from app.dashboard.panels.task import TaskPanel
from app.dashboard.panels.timeline import ReplayPanel
from app.dashboard.panels.view import ViewPanel
from app.dashboard.scene import BodySceneSync
from app.dashboard.server import access_policy, is_loopback_host, new_token, start_viser
from app.dashboard.sessions import TabSessions
from app.dashboard.setup import LoadedInputs, load_inputs
from app.dashboard.shared import SharedViews
from app.dashboard.tab import ClientSession, Layout, PanelTab, TabServices, without_panel
from app.dashboard.uploads import UploadReceiver
from app.dashboard.viser_downloads import DownloadSender
from app.recording.feed import Feeds
from app.recording.live_foxglove import FoxgloveLive
from app.sim.grasp import analyzer_for
from app.sim.simulation import Simulation
from app.streams.base import QueueSource
from app.streams.registry import build_source
from app.streams.spec import parse_source_spec
from hand_assets.ur3e import ARM_JOINTS

# On the page: what you see and who controls it, then one tab strip whose labels stay
# in view, so Synergy, Task and Recording are one click away even on a 900x600 screen.
PANELS: Layout = [
    ControlPanel,
    OverviewPanel,
    PanelTab("Synergy", (SynergyPanel, CoordinatesPanel, PlotsPanel)),
    PanelTab("Task", (TaskPanel, GraspPanel, ViewPanel, ArmPanel)),
    PanelTab("Recording", (RecordingPanel, PresetsPanel)),
    PanelTab("Source", (SourcePanel, ReplayPanel)),
    PanelTab("Help", (HelpPanel,)),
]


class Dashboard:
    def __init__(self, config: DashboardConfig) -> None:
        self.config = config
        # Everything that can be wrong with the arguments fails here, before binding.
        self.inputs: LoadedInputs = load_inputs(config)
        # Off loopback there is always a token: the one given, or a new one.
        self.token = config.token or (None if is_loopback_host(config.host) else new_token())
        self.policy = access_policy(config.host, self.token, config.allowed_origins)
        self.uploads = UploadReceiver(config.recordings_dir, config.max_upload_mb * 1024**2)
        self.downloads = DownloadSender()  # one download per tab, a budget for all
        self.lock = ControlLock()
        self.sessions = TabSessions(self.lock, on_leave=self.uploads.drop_client)
        self.gate = MessageGate(self.sessions.get, self.uploads)
        self.server: viser.ViserServer | None = None
        self.sim: Simulation | None = None
        self.core: TeleopCore | None = None
        self.grasp: GraspMonitor | None = None
        # What every tab shows alike, computed once per panel tick for all tabs.
        self.shared = SharedViews(1.0 / config.panel_hz)
        self._stop = threading.Event()
        self._threads: dict[str, LoopThread] = {}  # the control and view loops
        self._deferred_refresh = threading.Event()
        self.frames_sent = 0
        self._start_source: QueueSource | None = None  # opened by start(), not yet the core's

    # ---- lifecycle ----------------------------------------------------------------------
    def start(self) -> int:
        """Bind, start physics and the live loop; returns the bound port."""
        # The start source is opened before the server binds (and prints its banner):
        # a bad one (its options, a missing file or camera) is its own one-line error,
        # not one after a URL that is never served, nor hidden behind a busy port.
        spec = parse_source_spec(self.config.start_source)
        self._start_source = build_source(spec) if spec.is_stream else None
        try:
            server = start_viser(
                self.config.host,
                self.config.port,
                verbose=self.config.verbose,
                policy=self.policy,
                gate=self.gate,
                max_tabs=self.config.max_tabs,
            )
        except BaseException:  # a busy port: the source opened for nothing is closed
            if self._start_source is not None:
                self._start_source.close()
                self._start_source = None
            raise
        self.server = server
        try:
            self._build(server)
        except BaseException:
            self.stop()
            raise
        # The ~120k objects built so far (model, meshes, viser state) live as long as
        # the server. Left to the cyclic GC, every full collection walks them all with
        # the GIL held: a 400 ms stop of every thread, the live loop's included (the
        # sample-to-target p99 of ~400 ms; bench/load.py). Frozen, they are skipped.
        gc.collect()
        gc.freeze()
        return server.get_port()

    def _build(self, server: viser.ViserServer) -> None:
        sim = Simulation(self.config.scene, self.inputs.hand)
        self.sim = sim
        # A hand on a fixed mount has no arm: no arm driver, no Arm panel.
        self.panels = PANELS if sim.has_arm else without_panel(PANELS, ArmPanel)
        start_q = sim.snapshot().hand_q
        core = TeleopCore(self.inputs.database, sim, self.inputs.plan, start_posture=start_q)
        self.core = core
        self.recorder = self.inputs.make_recorder()
        self.foxglove = self._start_foxglove()
        # The live loop feeds the recorder and the Foxglove view alike (app/recording/feed.py).
        self.feeds = Feeds(self.recorder, self.foxglove)
        core.recorder = self.feeds
        self.scene_sync = BodySceneSync(server, sim.model)
        self.ghost = GhostFeed(
            GhostHand(
                server,
                sim.model,
                tuple(ARM_JOINTS) if sim.has_arm else (),
                hand_root_body=sim.hand.palm,
                hand_joints=sim.hand.joints,
            ),
            core,
            len(sim.hand.joints),
            lambda title, body: self.sessions.notify_controller(title, body, error=True),
            self.refresh_all,
        )
        self.arm = ArmDriver(sim, sim.hand.palm) if sim.has_arm else None
        self._palm_id = sim.model.body(sim.hand.palm).id
        analyzer = analyzer_for(sim)
        self.grasp = (
            None if analyzer is None else GraspMonitor(sim, analyzer, server, self.recorder)
        )
        self._task_done = False
        self._place_camera(server)
        sim.set_hand_target(core.target)
        if self.grasp is not None:
            self.grasp.start()
        sim.start(realtime=True)
        if self.config.source is None and self.config.scene == self.inputs.plan.task:
            # The scene's own demonstration plays under the paper's switching framework:
            # grasp synergy to grasp, the task's FDMS to manipulate, following its phases.
            core.select_synergy(BY_PHASE)
        source, self._start_source = self._start_source, None  # the core's from here
        core.install_source(parse_source_spec(self.config.start_source),
                            None if source is None else source.start())  # fmt: skip
        self.opener = SourceOpener(core, self.refresh_all)
        core.on_change(self._on_core_change)
        self.lock.on_change(self._on_control_change)
        server.on_client_connect(self._on_connect)
        server.on_client_disconnect(self._on_disconnect)
        config = self.config
        self._view_periods = {"scene": 1.0 / config.scene_hz, "panel": 1.0 / config.panel_hz}
        self._control_due = time.perf_counter()
        self._view_due = dict.fromkeys(self._view_periods, self._control_due)
        self._threads = {
            "control": LoopThread("fdms-dashboard-control", self._control_iteration, self._stop),
            "view": LoopThread("fdms-dashboard-view", self._view_iteration, self._stop),
        }
        for thread in self._threads.values():
            thread.start()

    def _start_foxglove(self) -> FoxgloveLive | None:
        if self.config.foxglove is None:
            return None
        host, port = self.config.foxglove
        live = FoxgloveLive(host, port, scene=self.config.scene + self.inputs.scene_suffix)
        live.start()  # a busy port: FdmsRuntimeError, and stop() undoes the rest
        return live

    def stop(self) -> None:
        self._stop.set()
        if self._start_source is not None:  # opened, never handed to the core
            self._start_source.close()
            self._start_source = None
        for thread in self._threads.values():
            if thread.is_alive():
                thread.join()
        if getattr(self, "grasp", None) is not None:
            self.grasp.stop()  # before the recorder: its last sample is recorded
        if getattr(self, "arm", None) is not None:
            self.arm.stop()
            self.arm = None  # type: ignore[assignment]
        if getattr(self, "opener", None) is not None:
            self.opener.join()  # an open in progress ends by itself (found, or timed out)
        if self.core is not None:
            self.core.close()
        if getattr(self, "recorder", None) is not None and self.recorder.recording:
            self.recorder.stop()
        if getattr(self, "foxglove", None) is not None:
            self.foxglove.stop()
            self.foxglove = None
        if self.sim is not None:
            self.sim.stop()  # joins the physics thread
        if self.server is not None:
            self.server.stop()
            self.server = None
        self.uploads.close()
        self.downloads.close()

    @property
    def url(self) -> str:
        """The address to open; off loopback it carries the access token."""
        assert self.server is not None
        host = self.config.host
        shown = f"[{host}]" if ":" in host else host
        query = f"/?token={self.token}" if self.token else ""
        return f"http://{shown}:{self.server.get_port()}{query}"

    def _place_camera(self, server: viser.ViserServer) -> None:
        """Look at the palm side of the hand, with the hand left of centre so the
        control panel on the right does not cover it."""
        assert self.sim is not None
        state = self.sim.snapshot()
        eye, look_at = front_view(
            state.xpos, state.xquat, self.sim.model.body(self.sim.hand.palm).id
        )
        server.initial_camera.position = tuple(eye)
        server.initial_camera.look_at = tuple(look_at)
        server.initial_camera.up = (0.0, 0.0, 1.0)

    # ---- clients ----------------------------------------------------------------------
    def _services(self) -> TabServices:
        assert self.sim is not None
        return TabServices(
            sim=self.sim,
            arm=self.arm,
            recorder=self.recorder,
            inputs=self.inputs,
            recordings_dir=self.config.recordings_dir,
            set_ghost=self.ghost.set_wanted,
            ghost_visible=lambda: self.ghost.wanted,
            set_ghost_as_recorded=self.ghost.set_as_recorded,
            ghost_as_recorded=lambda: self.ghost.as_recorded,
            refresh_all=self.refresh_all,
            opener=self.opener,
            source_view=self._shared_source_view,
            shared=self.shared,
            max_file_bytes=self.config.max_upload_mb * 1024**2,
            more_recording_dirs=self.config.allow_recordings_from,
            grasp=self.grasp,
            presets_dir=self.config.presets_dir,
            downloads=self.downloads,
        )

    def _on_connect(self, client: viser.ClientHandle) -> None:
        assert self.core is not None
        core = self.core
        self.sessions.connect(
            client.client_id,
            lambda: ClientSession(client, core, self.lock, self.panels, self._services()),
        )

    def _on_disconnect(self, client: viser.ClientHandle) -> None:
        self.sessions.disconnect(client.client_id)

    def _shared_source_view(self) -> SourceView:
        """``core.source_view()``, computed once per panel tick however many tabs ask."""
        assert self.core is not None
        return self.shared.get("source_view", self.core.source_view)

    def _on_control_change(self, state: ControlState) -> None:
        self.uploads.drop_all_but(state.controller_id)  # uploads are the controller's
        self.sessions.apply_control(state)

    def _on_core_change(self, what: str) -> None:
        if threading.current_thread() is self._threads.get("control"):
            self._deferred_refresh.set()  # see _refresh_deferred
            return
        self.sessions.refresh_after(what)

    def refresh_all(self) -> None:
        self.sessions.refresh_all()

    # ---- the live loop: control and view ----------------------------------------------
    # Two threads, so the glove's path never waits for a tab: the control loop waits
    # for samples and projects each as it arrives (or holds the sliders' posture at
    # 100 Hz); the view loop sends the scene at 60 Hz and the panels at 10 Hz. What
    # the view sends goes into viser's buffers (no lock is held across a send; the
    # websocket writes happen on viser's event loop), so a slow tab delays nobody.
    def _control_iteration(self) -> None:
        """Wait for a sample and project it, or hold the sliders' posture at 100 Hz."""
        assert self.core is not None
        core, period = self.core, 1.0 / self.config.control_hz
        # A stream is projected as each sample arrives; the 100 Hz tick is for the
        # sliders (and a paused stream), which have no samples to wake us.
        if core.source is not None and not core.paused:
            arrived = core.wait_for_sample(period)
            if arrived is not None:
                core.control_tick(first=arrived)
            return
        now = time.perf_counter()
        if now >= self._control_due:
            core.control_tick()
            self._control_due = next_due(self._control_due, period, now)
        wait = self._control_due - time.perf_counter()
        if wait > 0:
            self._stop.wait(wait)

    def _view_iteration(self) -> None:
        assert self.server is not None
        due, periods = self._view_due, self._view_periods
        now = time.perf_counter()
        scene_due, panel_due = now >= due["scene"], now >= due["panel"]
        # One atomic block per frame: the browser applies it at once, and viser wakes
        # its event loop once instead of once per message. A panel tick that falls due
        # with a scene frame shares its block (one wake, not two).
        if scene_due or panel_due:
            with self.server.atomic():
                if scene_due:
                    self._send_scene()
                if panel_due:
                    self._refresh_deferred()
                    self.shared.new_tick()
                    tabs = viser_guard.tab_limit(self.server)
                    for session in self.sessions.all():
                        if not tabs.behind(session.client_id):  # it would not see them
                            session.refresh_live()
        for name, period in periods.items():
            if now >= due[name]:
                due[name] = next_due(due[name], period, now)
        wait = min(due.values()) - time.perf_counter()
        if wait > 0:
            self._stop.wait(wait)

    @property
    def loop_cpu_s(self) -> float:
        """CPU seconds used by the control and view loops together."""
        return sum(thread.cpu_s for thread in self._threads.values())

    @property
    def loop_errors(self) -> int:
        return sum(thread.errors for thread in self._threads.values())

    def _refresh_deferred(self) -> None:
        """Rebuild the tabs after a change the control loop made (an automatic unit
        switch): done here, on the view loop, so the glove's path never waits for it."""
        if self._deferred_refresh.is_set():
            self._deferred_refresh.clear()
            self.refresh_all()

    def _send_scene(self) -> None:
        assert self.core is not None and self.sim is not None
        recorder = self.feeds
        # Not snapshot(): it also turns every MuJoCo contact into body names, most of
        # its cost (~0.4 ms a frame under load, ~2.5 % of a core), and neither the
        # scene nor the recording (time, joints, task, end-effector pose) uses them.
        state = self.sim.poses()
        recorder.record_sim(state, ee_body=self._palm_id)
        task = state.task
        if task.success and not self._task_done:
            recorder.record_event("task_success", text=task.text, task=task.name)
        self._task_done = task.success
        if not self.sessions:
            # Nobody watches: send nothing, and send everything to the next tab.
            self.scene_sync.invalidate()
            self.ghost.invalidate()
            return
        self.scene_sync.update(state.xpos, state.xquat)
        self.ghost.show(state.arm_q, self.frames_sent)
        self.frames_sent += 1
