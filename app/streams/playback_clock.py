"""The timeline of a stream played in real time: where it is, how fast it runs, paused or not.

Both played-back sources -- the synthetic glove and a recording's replay -- keep one.
The position runs ``speed × per_second`` units per wall-clock second while playing
(samples for the synthetic glove, seconds for a recording) and stops at ``end``.
It is re-anchored (position and wall time taken together) whenever the speed or the
playing state changes, so a change never makes it jump.

Its time need not be the wall clock's: :meth:`PlaybackClock.follow` gives it another
(a dashboard gives the simulation's physics time, so a replay keeps pace with its
physics on a machine too slow for real time; ``speed`` is then per physics second).

The clock has no lock of its own: each source changes it together with its own sample
index under the source's Condition, and must hold that Condition when it calls here.
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Callable

from synergies.errors import FdmsError

MIN_SPEED, MAX_SPEED = 0.25, 4.0
# Another time than the wall clock's moves in steps (the physics' 10 ms slices): a
# source waiting for it waits at least this long between looks, not ~0 s over and over
# when a sample is due a rounding error after the last step.
MIN_FOLLOWED_WAIT_S = 1e-3
# Following another time that has stood still this long (wall seconds), the timeline
# waits for it (the physics paused or stalled): not a lost stream.
STALLED_AFTER_S = 0.1


def _wall() -> float:
    return time.perf_counter()


def checked_speed(value: float, what: str, error: type[FdmsError] = FdmsError) -> float:
    """``value`` as a float if it is a playback speed, else ``error`` naming ``what``."""
    value = float(value)
    if not MIN_SPEED <= value <= MAX_SPEED:
        raise error(f"{what} {value} out of range {MIN_SPEED}..{MAX_SPEED}")
    return value


class PlaybackClock:
    def __init__(
        self,
        *,
        per_second: float = 1.0,
        end: float = math.inf,
        speed: float = 1.0,
        playing: bool = True,
        now: Callable[[], float] = _wall,
    ) -> None:
        self.per_second = per_second
        self.end = end
        self.speed = speed
        self.playing = playing
        self._now = now  # seconds, never decreasing
        self._anchor = 0.0  # the position at _anchor_wall
        self._anchor_wall = now()
        # The followed time when last seen to move, and the wall time then.
        self._seen = (self._anchor_wall, time.perf_counter())

    @property
    def follows_wall_clock(self) -> bool:
        return self._now is _wall

    def _time(self) -> float:
        value = self._now()
        if value != self._seen[0]:  # (its source looks at least every 0.1 s)
            self._seen = (value, time.perf_counter())
        return value

    def position(self) -> float:
        if not self.playing:
            return self._anchor
        elapsed = (self._time() - self._anchor_wall) * self.speed * self.per_second
        return min(self._anchor + elapsed, self.end)

    def move_to(self, position: float) -> None:
        """Go on from ``position`` now, playing or not as before."""
        self._anchor, self._anchor_wall = position, self._time()

    def follow(self, now: Callable[[], float]) -> None:
        """Run on ``now``'s time from here (seconds, never decreasing), without a jump."""
        position = self.position()
        self._now = now
        self.move_to(position)

    def set_speed(self, speed: float) -> None:
        self.move_to(self.position())
        self.speed = speed

    def pause(self, at: float | None = None) -> None:
        """Stop where the clock is (or at ``at``)."""
        self._anchor = self.position() if at is None else at
        self.playing = False

    def play(self, at: float | None = None) -> None:
        """Run on from where the clock stopped (or from ``at``)."""
        self.move_to(self._anchor if at is None else at)
        self.playing = True

    def start_now(self) -> None:
        """Let the time until now not count (the reader of the clock starts now)."""
        self.move_to(self._anchor)

    def wall_seconds(self, span: float) -> float:
        """Wall seconds the clock takes to run ``span`` at its speed (on another time
        than the wall clock's, an estimate: callers wait this long at most, then look)."""
        seconds = span / (self.speed * self.per_second)
        return seconds if self.follows_wall_clock else max(seconds, MIN_FOLLOWED_WAIT_S)

    def stalled(self) -> bool:
        """Following another time, has it stood still for STALLED_AFTER_S (wall)?"""
        if self.follows_wall_clock:
            return False
        self._time()
        return time.perf_counter() - self._seen[1] >= STALLED_AFTER_S


class PlaybackControls:
    """The playing flag, speed and pause of a source that keeps a :class:`PlaybackClock`
    (``_clock``) under its Condition (``_control``); ``play`` and ``step`` are its own."""

    _clock: PlaybackClock
    _control: threading.Condition
    # Named in the error for a speed out of range.
    speed_name: str = "replay speed"
    speed_error: type[FdmsError] = FdmsError

    @property
    def playing(self) -> bool:
        return self._clock.playing

    @property
    def speed(self) -> float:
        return self._clock.speed

    @speed.setter
    def speed(self, value: float) -> None:
        value = checked_speed(value, self.speed_name, self.speed_error)
        with self._control:
            self._clock.set_speed(value)
            self._control.notify_all()

    def pause(self) -> None:
        with self._control:
            self._clock.pause()
            self._control.notify_all()

    @property
    def follows_wall_clock(self) -> bool:
        return self._clock.follows_wall_clock

    def follow(self, now: Callable[[], float]) -> None:
        """Pace the timeline by ``now`` (e.g. a simulation's physics time) from here."""
        with self._control:
            self._clock.follow(now)
            self._control.notify_all()

    @property
    def waiting(self) -> bool:
        """Playing on a followed time that stands still (the physics paused): the
        stream waits for it, it is not lost.

        Without the Condition: ``lost`` is read under the queue's lock (``stats``) while
        the source thread emits under the Condition into that queue, so taking it here
        would deadlock them. It reads two fields, and the clock's stall mark (a tuple
        swapped whole) may be set by either thread: at worst a look 0.1 s late."""
        clock = self._clock
        return clock.playing and clock.stalled()

    @property
    def lost(self) -> bool:
        """A paused replay is not a lost stream, nor one waiting for its physics."""
        return self.playing and not self.waiting and super().lost  # type: ignore[misc]
