"""The played-back sources' timeline: no jump on a change of speed or state, a stop at the end."""

from __future__ import annotations

import pytest

from app.streams import playback_clock
from app.streams.playback_clock import PlaybackClock, checked_speed
from synergies.errors import FdmsError


class FakeWall:
    def __init__(self) -> None:
        self.now = 100.0

    def __call__(self) -> float:
        return self.now


@pytest.fixture
def wall(monkeypatch: pytest.MonkeyPatch) -> FakeWall:
    fake = FakeWall()
    monkeypatch.setattr(playback_clock.time, "perf_counter", fake)
    return fake


def test_runs_at_speed_times_units_per_second(wall: FakeWall) -> None:
    clock = PlaybackClock(per_second=100.0, speed=0.5)
    wall.now += 2.0
    assert clock.position() == pytest.approx(100.0)
    assert clock.wall_seconds(50.0) == pytest.approx(1.0)


def test_a_change_of_speed_or_state_never_jumps(wall: FakeWall) -> None:
    clock = PlaybackClock()
    wall.now += 1.0
    clock.set_speed(2.0)
    assert clock.position() == pytest.approx(1.0)
    wall.now += 1.0
    assert clock.position() == pytest.approx(3.0)
    clock.pause()
    wall.now += 5.0
    assert clock.position() == pytest.approx(3.0)
    clock.play()
    wall.now += 0.5
    assert clock.position() == pytest.approx(4.0)


def test_stops_at_its_end_and_moves_where_told(wall: FakeWall) -> None:
    clock = PlaybackClock(end=2.0)
    wall.now += 10.0
    assert clock.position() == 2.0
    clock.move_to(0.5)
    assert clock.position() == 0.5 and clock.playing
    clock.pause(at=1.5)
    assert clock.position() == 1.5 and not clock.playing
    clock.play(at=0.0)
    wall.now += 1.0
    assert clock.position() == pytest.approx(1.0)


def test_start_now_lets_the_time_before_not_count(wall: FakeWall) -> None:
    clock = PlaybackClock()
    wall.now += 7.0
    clock.start_now()
    wall.now += 1.0
    assert clock.position() == pytest.approx(1.0)


def test_following_another_time_goes_on_from_where_it_was_at_that_time(wall: FakeWall) -> None:
    physics = FakeWall()  # e.g. a simulation's physics seconds, behind the wall clock
    clock = PlaybackClock(per_second=100.0)
    assert clock.follows_wall_clock
    wall.now += 1.0
    clock.follow(physics)
    assert not clock.follows_wall_clock
    assert clock.position() == pytest.approx(100.0)  # no jump
    wall.now += 5.0  # the wall clock runs on, the physics stands still: so does the clock
    assert clock.position() == pytest.approx(100.0)
    physics.now += 0.5
    assert clock.position() == pytest.approx(150.0)
    clock.set_speed(2.0)  # a speed is per second of the followed time
    physics.now += 0.5
    assert clock.position() == pytest.approx(250.0)
    # The followed time moves in steps: a wait for it is never ~0 s (a busy loop).
    assert clock.wall_seconds(1e-9) == playback_clock.MIN_FOLLOWED_WAIT_S
    assert not clock.stalled()  # it moved just now
    wall.now += 1.0
    assert clock.stalled()  # a second of wall time, the followed time still
    clock.pause()
    physics.now += 1.0
    assert clock.position() == pytest.approx(250.0)


@pytest.mark.parametrize("speed", [0.1, 4.5, float("nan")])
def test_a_speed_out_of_range_names_it(speed: float) -> None:
    with pytest.raises(FdmsError, match=r"replay speed .* out of range 0\.25\.\.4\.0"):
        checked_speed(speed, "replay speed")
