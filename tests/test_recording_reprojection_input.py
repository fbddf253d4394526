"""Re-projecting an untrusted recording: /events that are not synergy switches as fdms
records them are left out, as a malformed sample is; never a traceback."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest

from app.mcapfile.reader import load_recording
from app.mcapfile.schemas import EVENTS, GLOVE_RAW
from app.mcapfile.writer import RecordingWriter
from app.recording.reprojection import reproject, switch_events
from synergies.database import SynergyDatabase
from synergies.errors import FdmsError
from synergies.glove import GLOVE_22
from synergies.hand import HAND

T0 = 1_800_000_000 * 10**9  # a log time in ns since the Unix epoch
PERIOD_NS = 10**7  # 100 Hz
LOCK = [0.0] * HAND.n_joints


def _switch(**detail: Any) -> dict[str, Any]:
    return {"t": 0.1, "type": "synergy_switch", "detail": detail}


GOOD = _switch(synergy="grasp", pcs=2, lock=LOCK, stream_t=0.1)
NOT_SWITCHES = {
    "detail a number": {"t": 0.1, "type": "synergy_switch", "detail": 5},
    "detail a text": {"t": 0.1, "type": "synergy_switch", "detail": "synergy"},
    "no lock": _switch(synergy="grasp", pcs=2, stream_t=0.1),
    "lock not numbers": _switch(synergy="grasp", pcs=2, lock=["a"] * 10, stream_t=0.1),
    "lock past a float": _switch(synergy="grasp", pcs=2, lock=[10**400] * 10, stream_t=0.1),
    "lock NaN (null)": _switch(synergy="grasp", pcs=2, lock=[None] * 10, stream_t=0.1),
    "synergy not a name": _switch(synergy=["grasp"], pcs=2, lock=LOCK, stream_t=0.1),
    "pcs not an integer": _switch(synergy="grasp", pcs="2", lock=LOCK, stream_t=0.1),
    "no time": {"type": "synergy_switch", "detail": {"synergy": "grasp", "pcs": 2, "lock": LOCK}},
    "time not a number": _switch(synergy="grasp", pcs=2, lock=LOCK, stream_t="soon"),
    "time past a float": _switch(synergy="grasp", pcs=2, lock=LOCK, stream_t=10**400),
}


def _recording(path: Path, events: list[dict[str, Any]]) -> Path:
    """30 glove samples, then ``events`` logged with sample 10 (the first) and after."""
    with RecordingWriter(path) as writer:
        for i in range(30):
            sample = {"t": i / 100, "kind": "raw", "name": list(GLOVE_22)}
            writer.write(GLOVE_RAW, {**sample, "position": [0.3] * 22}, T0 + i * PERIOD_NS)
            if i >= 10 and i - 10 < len(events):
                writer.write(EVENTS, events[i - 10], T0 + i * PERIOD_NS)
    return path


@pytest.fixture(scope="module")
def database() -> SynergyDatabase:
    return SynergyDatabase.build_default()


@pytest.mark.parametrize("bad", NOT_SWITCHES.values(), ids=NOT_SWITCHES.keys())
def test_an_event_that_is_no_switch_is_left_out(
    tmp_path: Path, database: SynergyDatabase, bad: dict[str, Any]
) -> None:
    """Before, a KeyError, TypeError, ValueError or OverflowError traceback; now the
    bad event is left out, before and after the recorded switch it stands beside."""
    recording = load_recording(_recording(tmp_path / "e.mcap", [bad, GOOD, bad]))
    assert len(switch_events(recording)) == 1
    followed = reproject(recording, database=database)
    held = reproject(recording, database=database, synergy="grasp", pcs=2)
    assert followed.accepted.all() and held.accepted.all()
    np.testing.assert_array_equal(followed.targets, held.targets)


def test_only_events_that_are_no_switch_is_one_line(
    tmp_path: Path, database: SynergyDatabase
) -> None:
    """Nothing to follow, as in a file without switches; holding a synergy still works."""
    recording = load_recording(_recording(tmp_path / "e.mcap", list(NOT_SWITCHES.values())))
    with pytest.raises(FdmsError, match="no recorded synergy to follow$"):
        reproject(recording, database=database)
    assert reproject(recording, database=database, synergy="grasp", pcs=2).accepted.all()


def test_a_switch_the_switcher_cannot_make_is_one_line(
    tmp_path: Path, database: SynergyDatabase
) -> None:
    """Well formed, but not for this database or hand: the switcher's one line."""
    for detail, error in (
        ({"synergy": "nope", "pcs": 2, "lock": LOCK}, "nope"),
        ({"synergy": "grasp", "pcs": 99, "lock": LOCK}, "number of PCs 99"),
        ({"synergy": "grasp", "pcs": 2, "lock": [0.0] * 3}, "10 finite angles"),
    ):
        events = [GOOD, _switch(**detail, stream_t=0.2)]
        recording = load_recording(_recording(tmp_path / "e.mcap", events))
        with pytest.raises(FdmsError, match=error):
            reproject(recording, database=database)


def test_a_switch_without_pcs_or_with_the_old_clock_is_followed(
    tmp_path: Path, database: SynergyDatabase
) -> None:
    """No ``pcs`` keeps the count; a file from before events had one clock keeps the
    time in ``t``, and a newer one need not have it. All are switches (before: KeyError
    'pcs', KeyError 't')."""
    keeps_count = _switch(synergy="fdms:MFFFF", lock=LOCK, stream_t=0.15)
    old_clock = {"t": 0.2, "type": "synergy_switch", "detail": {"synergy": "grasp", "pcs": 2}}
    old_clock["detail"]["lock"] = LOCK
    new_clock_only = {"type": "synergy_switch", "detail": {**GOOD["detail"], "stream_t": 0.12}}
    cases = ([keeps_count, GOOD], [old_clock, GOOD], [new_clock_only], [GOOD, keeps_count])
    for events in cases:
        recording = load_recording(_recording(tmp_path / "e.mcap", events))
        assert len(switch_events(recording)) == len(events)
        assert reproject(recording, database=database).accepted.all()
