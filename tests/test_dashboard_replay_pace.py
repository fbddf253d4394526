"""A replay in the dashboard keeps pace with its physics, not with the wall clock.

On a machine too slow for real time the physics falls behind the wall clock; a
demonstration played on the wall clock then runs faster than its physics (the scissors'
open-close cycles outrun the fingers and the task fails, which it does not at real
time). With the physics' real-time loop running, the dashboard's replay follows the
physics' own time: the physics stalls, the replay waits.
"""

from __future__ import annotations

from collections.abc import Iterator

import pytest
from core_fixtures import teleop_core

from app.dashboard.core import TeleopCore
from synergies.database import SynergyDatabase

DEMO = "synthetic:switch"
GUARD_S = 60.0  # a hung stream only


@pytest.fixture(scope="module")
def database() -> SynergyDatabase:
    return SynergyDatabase.build_default()


@pytest.fixture()
def core(database: SynergyDatabase) -> Iterator[TeleopCore]:
    with teleop_core("switch", database) as teleop:
        yield teleop


def drain(core: TeleopCore) -> None:
    """Take what the glove has made (a sample in flight too)."""
    while core.wait_for_sample(0.2) is not None:
        core.source.drain()


def stalled(core: TeleopCore) -> None:
    """Pause the physics behind the replay's back, as an overloaded machine stalls it,
    and wait until it has stopped (a slice may be in flight)."""
    core.sim.set_paused(True)
    last = -1.0
    while core.sim.physics_seconds() != last:
        last = core.sim.physics_seconds()
        core.wait_for_sample(0.05)


def test_a_replay_waits_for_its_stalled_physics(core: TeleopCore) -> None:
    core.sim.start(realtime=True)
    try:
        core.set_source(DEMO)
        glove = core.source
        assert not glove.follows_wall_clock
        assert core.wait_for_sample(GUARD_S) is not None  # it plays
        stalled(core)
        drain(core)
        # At 100 Hz the wall clock would make ~50 samples meanwhile: none comes.
        assert core.wait_for_sample(0.5) is None
        # ...and the glove, still playing, waits for its physics: it is not lost.
        assert glove.playing and glove.waiting and not glove.lost
        core.sim.set_paused(False)
        assert core.wait_for_sample(GUARD_S) is not None  # and plays on with the physics
        # The physics' speed is the replay's: the glove's own speed stays 1.
        core.set_sim_speed(0.5)
        assert core.sim.speed == 0.5 and glove.speed == 1.0
    finally:
        core.sim.stop()


def test_without_a_real_time_loop_a_replay_stays_on_the_wall_clock(core: TeleopCore) -> None:
    # The negative control: physics stepped by hand (none here), the glove plays on.
    core.set_source(DEMO)
    assert core.source.follows_wall_clock
    assert core.wait_for_sample(GUARD_S) is not None
    core.source.drain()
    assert core.wait_for_sample(GUARD_S) is not None  # no physics stepped, samples come
