"""The real-time synthetic glove's timeline: pause, step, play, speed, restart.

Waits on conditions only (a sample arriving); the counts checked are exact because a
paused glove emits nothing but what it is stepped by."""

from __future__ import annotations

import threading
import time
from pathlib import Path

import pytest

from app.streams.sources.recording import ReplaySource
from app.streams.sources.synthetic import SyntheticConfig, SyntheticGlove
from app.streams.spec import SourceSpecError

GUARD_S = 30.0
SAMPLE = Path(__file__).resolve().parents[1] / "recordings" / "sample-switch.mcap"


def glove() -> SyntheticGlove:
    # No injected invalid bytes: every step is one sample out.
    return SyntheticGlove(SyntheticConfig(scenario="switch", invalid_rate=0.0)).start()


def read_n(source: SyntheticGlove, n: int) -> list:
    out = []
    for _ in range(n):
        sample = source.read(timeout=GUARD_S)
        assert sample is not None, "no sample (hung glove)"
        out.append(sample)
    return out


def test_paused_the_glove_sends_only_its_steps_and_plays_on_from_there() -> None:
    with glove() as source:
        read_n(source, 3)
        source.pause()
        source.drain()
        assert source.read(timeout=0.3) is None  # paused: nothing comes
        assert not source.lost  # and a paused glove is not a lost stream
        source.step(2)
        stepped = read_n(source, 2)
        assert source.read(timeout=0.2) is None
        source.play()
        after = read_n(source, 1)[0]
        # Timestamps go on from the step, not from where the wall clock got to.
        period = 1.0 / source.config.rate_hz
        assert after.t == pytest.approx(stepped[-1].t + period)


def test_restart_jumps_to_the_next_loop_of_the_motion_with_growing_timestamps() -> None:
    with glove() as source:
        first = read_n(source, 5)[-1]
        source.restart()
        source.drain()
        sample = read_n(source, 1)[0]
        assert sample.t > first.t
        assert source.motion_index(sample.t) in (0, 1)  # the motion's start
        assert sample.t == pytest.approx(len(source.motion) / source.config.rate_hz, abs=0.011)


def test_speed_is_bounded() -> None:
    with glove() as source:
        source.speed = 2.0
        assert source.speed == 2.0
        with pytest.raises(SourceSpecError):
            source.speed = 10.0
        assert source.speed == 2.0


@pytest.mark.parametrize("kind", ["synthetic", "recording"])
def test_a_source_on_a_followed_clock_and_its_stats_never_deadlock(kind: str) -> None:
    """``stats()`` reads ``lost`` under the queue's lock while the source thread emits
    under its timeline's Condition into that queue: ``lost`` must not take the
    Condition (it did, and a dashboard's replay stopped for good in a CI run)."""
    if kind == "synthetic":
        source = SyntheticGlove(SyntheticConfig(scenario="switch", rate_hz=2000.0))
    else:
        source = ReplaySource(SAMPLE, speed=4.0, loop=True)
    source.follow(lambda: time.perf_counter())  # another clock than the wall's
    source.start()
    done = threading.Event()

    def read_stats() -> None:
        for _ in range(20_000):
            source.stats()
        done.set()

    reader = threading.Thread(target=read_stats, daemon=True)
    reader.start()
    reader.join(GUARD_S)  # a hang guard: it deadlocked within a few hundred calls
    # Deadlocked, the (daemon) threads are left as they are: closing would hang too.
    assert done.is_set(), "stats() and the source thread deadlocked"
    try:
        source.drain()
        assert source.read(timeout=GUARD_S) is not None  # and it goes on emitting
    finally:
        source.close()
