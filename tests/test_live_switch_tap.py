"""The live recorder's tap records every switch the switcher made since it last looked,
and the switcher's history stays bounded however fast a sender forces switches."""

from __future__ import annotations

from types import SimpleNamespace
from typing import Any

from app.recording.live import PipelineTap
from synergies.database import SynergyDatabase
from synergies.datasets import grasp_set
from synergies.hand import HAND
from synergies.switching import EVENTS_KEPT, SynergySwitcher


class EventLog:
    """What a recorder is told (``record_event``), in order."""

    def __init__(self) -> None:
        self.events: list[tuple[str, dict[str, Any]]] = []

    def record_event(self, kind: str, **fields: Any) -> None:
        self.events.append((kind, fields))


def toggle(switcher: SynergySwitcher, n: int, t0: float) -> None:
    for i in range(n):
        unit = "MFFFF" if i % 2 == 0 else "MMFFF"
        switcher.set_unit(unit, switcher.last_target, t0 + 0.01 * (i + 1))


def test_the_tap_records_each_switch_once_and_the_last_kept_after_a_flood() -> None:
    db = SynergyDatabase.build(grasp_set())
    switcher = SynergySwitcher(db, "grasp", 2, HAND.flat_posture())
    pipeline, log, tap = SimpleNamespace(switcher=switcher), EventLog(), PipelineTap()
    tap.record_switches(log, pipeline)  # the starting point
    toggle(switcher, 3, 0.0)
    tap.record_switches(log, pipeline)
    tap.record_switches(log, pipeline)  # nothing new: nothing recorded
    kinds = [kind for kind, _ in log.events]
    assert kinds == ["synergy_switch", "synergy_switch", "unit_toggle", "unit_toggle"]
    assert [f["unit"] for _, f in log.events[1:]] == ["MFFFF", "MMFFF", "MFFFF"]
    # More switches between two looks than the switcher keeps: the kept ones, in order.
    log.events.clear()
    toggle(switcher, EVENTS_KEPT + 10, 1.0)
    tap.record_switches(log, pipeline)
    assert len(log.events) == EVENTS_KEPT == len(switcher.events)
    assert log.events[-1][1]["stream_t"] == switcher.events[-1].t
