"""The live grasp analysis behind the dashboard's Grasp panel, off the physics thread.

An observer on the simulation (``Simulation.observers``, the physics thread) copies the
hand–object contacts at most ``GRASP_HZ`` times a second (of simulated and of wall
time) — a ``ContactSet``,
tens of microseconds — and only while someone looks: a Grasp panel read it within the
last ``WATCH_S``, or the recorder records. A worker thread of its own turns the latest
copy into a ``GraspSample`` (the convex hull: ~1-3 ms here), keeps the last
``HISTORY_S`` seconds for the plots, records it on ``/grasp/quality`` while recording,
and redraws the contact arrows: one arrow per contact, pointing into the object along
its normal, as long as its normal force (``MM_PER_N``), green when it sticks and red
when it slides (its slip margin). Neither the physics nor the dashboard's live loop
computes anything; the panels read a copy.
"""

from __future__ import annotations

import threading
import time
from collections import deque
from dataclasses import dataclass
from typing import Any

import numpy as np
import viser

from app.sim import grasp_math as gm
from app.sim.grasp import ContactSet, GraspAnalyzer, GraspObserver, GraspSample

GRASP_HZ = 30.0
HISTORY_S = 10.0
WATCH_S = 1.0  # nobody read the analysis this long: stop sampling
ARROWS_NODE = "/grasp/contacts"
MM_PER_N = 5.0
ARROW_MIN_M, ARROW_MAX_M = 0.012, 0.04  # long enough to leave the finger
STICK_RGB, SLIDE_RGB = np.array([46, 204, 113]), np.array([231, 76, 60])


@dataclass(frozen=True)
class GraspView:
    """What a Grasp panel draws: the latest sample and the recent history."""

    latest: GraspSample | None
    t: np.ndarray  # (n,) simulation time
    epsilon: np.ndarray
    slip_margin: np.ndarray
    slip_margin_weighted: np.ndarray
    version: int


def arrow_points(contacts: ContactSet) -> np.ndarray:
    """(n, 2, 3) tail and head of each contact's arrow: the head at the contact point,
    the tail outside the object along the normal, the length its normal force."""
    length = np.clip(contacts.forces[:, 0] * MM_PER_N / 1000.0, ARROW_MIN_M, ARROW_MAX_M)
    head = contacts.world_points
    tail = head - contacts.world_normals * length[:, None]
    return np.stack([tail, head], axis=1).astype(np.float32)


def arrow_colours(contacts: ContactSet) -> np.ndarray:
    """(n, 3) green (far from sliding) to red (sliding, or a touch that does not push)."""
    margins = gm.slip_margins(
        contacts.forces, contacts.mu, contacts.torsion_torque, contacts.torsion
    )
    m = np.clip(np.nan_to_num(margins, nan=0.0), 0.0, 1.0)[:, None]
    return (SLIDE_RGB + (STICK_RGB - SLIDE_RGB) * m).astype(np.uint8)


class GraspMonitor:
    def __init__(
        self,
        sim: Any,
        analyzer: GraspAnalyzer,
        server: viser.ViserServer | None = None,
        recorder: Any = None,
        rate_hz: float = GRASP_HZ,
    ) -> None:
        self.sim = sim
        self.analyzer = analyzer
        self.recorder = recorder
        self._server = server
        self._observer = GraspObserver(
            analyzer, self._take, rate_hz, analyse=False, active=self._wanted
        )
        self._lock = threading.Lock()
        self._slot: ContactSet | None = None
        self._wake = threading.Event()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        n = int(HISTORY_S * rate_hz)
        self._history: deque[GraspSample] = deque(maxlen=n)
        self._latest: GraspSample | None = None
        self.latest_contacts: ContactSet | None = None  # what the latest sample analysed
        self._version = 0
        self._last_read = -np.inf
        self._last_take = -np.inf
        self._period = 1.0 / rate_hz
        self._view: GraspView | None = None
        # (thread CPU of one analysis, its contact count), the last thousand.
        self.compute_s: deque[tuple[float, int]] = deque(maxlen=1000)
        self.cpu_s = 0.0  # the worker thread's CPU so far
        self.samples = 0
        self.arrows: viser.ArrowsHandle | None = None
        self._arrow_count = -1

    # -- lifecycle -----------------------------------------------------------------------
    def start(self) -> None:
        self.sim.observers.append(self._observer)
        self._thread = threading.Thread(target=self._run, name="fdms-grasp")
        self._thread.start()

    def stop(self) -> None:
        if self._observer in self.sim.observers:
            self.sim.observers.remove(self._observer)
        self._stop.set()
        self._wake.set()
        if self._thread is not None:
            self._thread.join()
            self._thread = None

    # -- physics thread ------------------------------------------------------------------
    def _wanted(self) -> bool:
        now = time.monotonic()
        # At most rate_hz copies a wall-clock second too: physics that runs ahead of
        # the clock (catching up after a reset) must not multiply the analyses.
        if now - self._last_take < self._period:
            return False
        recording = self.recorder is not None and self.recorder.recording
        return recording or now - self._last_read < WATCH_S

    def _take(self, contacts: ContactSet) -> None:
        self._last_take = time.monotonic()
        with self._lock:
            self._slot = contacts  # an older copy not analysed yet is dropped
        self._wake.set()

    # -- the worker ----------------------------------------------------------------------
    def _run(self) -> None:
        cpu0 = time.thread_time()
        while not self._stop.is_set():
            self._wake.wait(0.25)
            self._wake.clear()
            with self._lock:
                contacts, self._slot = self._slot, None
            if contacts is not None:
                start = time.thread_time()
                self._analyse(contacts)
                self.compute_s.append((time.thread_time() - start, contacts.count))
            self.cpu_s = time.thread_time() - cpu0

    def _analyse(self, contacts: ContactSet) -> None:
        sample = self.analyzer.analyse(contacts)
        with self._lock:
            if self._history and sample.time < self._history[-1].time:
                self._history.clear()  # the scene was reset: a new time line
            self._history.append(sample)
            self._latest = sample
            self.latest_contacts = contacts
            self._version += 1
            self.samples += 1
        if self.recorder is not None and self.recorder.recording:
            self.recorder.record_grasp(sample)
        self._draw(contacts)

    def _draw(self, contacts: ContactSet) -> None:
        server = self._server
        if server is None:
            return
        if self.arrows is None:
            self.arrows = server.scene.add_arrows(
                ARROWS_NODE,
                points=np.zeros((1, 2, 3), dtype=np.float32),
                colors=np.array([STICK_RGB], dtype=np.uint8),
                shaft_radius=0.0012,
                head_radius=0.003,
                head_length=0.004,
                visible=False,
            )
        if contacts.count == 0:
            if self.arrows.visible:
                self.arrows.visible = False
            return
        # Points and colours of one count go in one atomic block: a browser never
        # draws n points with m colours.
        with server.atomic():
            self.arrows.points = arrow_points(contacts)
            self.arrows.colors = arrow_colours(contacts)
            if not self.arrows.visible:
                self.arrows.visible = True
        self._arrow_count = contacts.count

    # -- panels --------------------------------------------------------------------------
    def view(self) -> GraspView:
        """The latest analysis and its history; reading it keeps the sampling on."""
        self._last_read = time.monotonic()
        with self._lock:
            cached = self._view
            if cached is not None and cached.version == self._version:
                return cached  # every tab asks at the panel rate; build once per sample
            history = list(self._history)
            latest, version = self._latest, self._version
        view = GraspView(
            latest=latest,
            t=np.array([s.time for s in history]),
            epsilon=np.array([s.epsilon for s in history]),
            slip_margin=np.array([s.slip_margin for s in history]),
            slip_margin_weighted=np.array([s.slip_margin_weighted for s in history]),
            version=version,
        )
        with self._lock:
            self._view = view
        return view

    @property
    def arrow_count(self) -> int:
        """Arrows drawn by the last update (0 while hidden, -1 before the first)."""
        if self.arrows is not None and not self.arrows.visible:
            return 0
        return self._arrow_count
