"""The simulation's own thread: physics stepped in slices paced to the wall clock.

A slice is ``REALTIME_SLICE`` of simulated time; after each the thread sleeps until the
wall clock (scaled by the speed) catches up. Paused, it steps nothing until resumed or
stepped a slice by hand. A machine too slow for real time steps back to back, and
``_realtime_factor`` says how far behind it is.
"""

from __future__ import annotations

import threading
import time

import mujoco

from synergies.errors import FdmsError

REALTIME_SLICE = 0.01
# The real-time loop's speeds (the dashboard's x0.25..x2); 1 is real time.
MIN_SPEED, MAX_SPEED = 0.25, 2.0


class RealtimeLoop:
    """The pacing half of :class:`app.sim.simulation.Simulation` (its ``step``,
    ``model`` and ``data`` are the subclass's)."""

    model: mujoco.MjModel
    data: mujoco.MjData

    def __init__(self, thread_name: str) -> None:
        self._thread_name = thread_name
        self._thread: threading.Thread | None = None
        self._stop = threading.Event()
        self._realtime_factor: float | None = None
        # The real-time loop's pace: paused, speed, and a flag to re-anchor its clock
        # (after a reset the simulated time starts over; see _loop).
        self._paused = False
        self._speed = 1.0
        self._repace = threading.Event()
        self._physics_seconds = 0.0  # simulated seconds stepped, resets included

    def physics_seconds(self) -> float:
        """Simulated seconds stepped since this simulation was made: a clock that never
        goes back (a reset starts the data's time over, not this) and stands still
        while the physics is paused or behind, so a replay paced by it keeps pace with
        its physics on a machine too slow for real time."""
        return self._physics_seconds

    def step(self, n: int = 1) -> None:
        raise NotImplementedError

    @property
    def running(self) -> bool:
        return self._thread is not None and self._thread.is_alive()

    def start(self, realtime: bool = True) -> None:
        if self.running:
            return
        self._stop.clear()
        self._thread = threading.Thread(target=self._loop, args=(realtime,), name=self._thread_name)
        self._thread.start()

    def stop(self, timeout: float = 5.0) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout)
            self._thread = None

    # -- pace of the real-time loop ---------------------------------------------
    @property
    def paused(self) -> bool:
        return self._paused

    @property
    def speed(self) -> float:
        return self._speed

    def set_paused(self, paused: bool) -> None:
        """Hold the physics where it is (the real-time loop stops stepping)."""
        self._paused = bool(paused)
        self._repace.set()

    def set_speed(self, speed: float) -> None:
        """Simulated seconds per wall second of the real-time loop, MIN..MAX_SPEED."""
        value = float(speed)
        if not MIN_SPEED <= value <= MAX_SPEED:
            raise FdmsError(f"simulation speed {speed!r}: must be {MIN_SPEED:g}..{MAX_SPEED:g}")
        self._speed = value
        self._repace.set()

    def step_slice(self) -> None:
        """While paused: advance one slice of the real-time loop (10 ms)."""
        if not self._paused:
            raise FdmsError("pause the simulation first to step it")
        self.step(self._slice_steps())

    def _slice_steps(self) -> int:
        return max(1, int(round(REALTIME_SLICE / self.model.opt.timestep)))

    def _loop(self, realtime: bool) -> None:
        steps = self._slice_steps()
        wall0 = time.perf_counter()
        sim0 = self.data.time
        while not self._stop.is_set():
            if self._repace.is_set():  # paused, resumed, a new speed or a reset
                self._repace.clear()
                wall0, sim0 = time.perf_counter(), self.data.time
            if self._paused:
                self._realtime_factor = 0.0
                self._stop.wait(REALTIME_SLICE * 5)
                continue
            self.step(steps)
            wall = time.perf_counter() - wall0
            simulated = self.data.time - sim0
            if wall > 0:
                self._realtime_factor = simulated / wall
            if realtime:
                ahead = simulated / self._speed - wall
                if ahead > 0:
                    self._stop.wait(ahead)
