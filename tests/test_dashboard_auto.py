"""Automatic FDMS selection in the dashboard's core, on a real simulation and the real
synthetic glove (no browser; the browser test switches to it through the GUI)."""

from __future__ import annotations

from collections.abc import Iterator

import pytest
from core_fixtures import teleop_core

from app.dashboard.auto import AUTO
from app.dashboard.core import TeleopCore
from synergies.errors import FdmsError
from synergies.tasks import TaskPlan


@pytest.fixture()
def core() -> Iterator[TeleopCore]:
    with teleop_core("bare") as teleop:
        yield teleop


def stream_until(core: TeleopCore, done) -> None:
    while not done():
        core.control_tick(first=core.wait_for_sample(0.05))


def test_auto_follows_the_glove_holds_on_request_and_ends_on_a_manual_choice(core):
    assert core.synergy_choices()[-1] == AUTO
    with pytest.raises(FdmsError):
        core.set_auto_hold(True)  # not in auto mode
    core.set_source("synthetic:switch?realtime=0")
    seen: list[str] = []
    core.on_change(seen.append)
    core.select_synergy(AUTO)
    view = core.synergy_view()
    assert view.selection == AUTO and view.auto is not None
    assert view.status.startswith("Auto (Markov): Grasp synergy MMMMM")
    version = core.structure_version
    # The switch demo: the thumb presses after the grasp -> MFFFF, announced as a change.
    stream_until(core, lambda: core.switcher.unit.code == "MFFFF")
    assert core.structure_version > version and seen.count("synergy") >= 2
    assert "FDMS MFFFF" in core.synergy_view().status
    t, series = core.auto_mode.series()
    assert len(t) > 100 and series[0][0] == "MFFFF" and series[0][1][-1] > 0.5
    # Hold: the unit stays through the next grasp, while the posterior moves on.
    core.set_auto_hold(True)
    assert core.synergy_view().status.endswith("unit held")
    stream_until(core, lambda: core.auto_mode.auto.selector.top(1)[0][0] == "MMMMM")
    assert core.switcher.unit.code == "MFFFF"
    core.set_auto_hold(False)
    stream_until(core, lambda: core.switcher.unit.code == "MMMMM")
    # A finger toggle is a manual choice: automatic selection stops.
    core.set_finger("pinky", "F")
    assert core.auto_mode is None and core.pipeline.auto is None
    assert core.synergy_view().auto is None


def test_auto_survives_a_source_change_and_pcs_apply_to_every_unit(core):
    core.select_synergy(AUTO)  # sliders: nothing to observe, the unit stays
    for _ in range(5):
        core.control_tick()
    assert core.switcher.unit.code == "MMMMM"
    core.set_pcs(1)
    core.set_source("synthetic:switch?realtime=0")
    assert core.pipeline.auto is core.auto_mode.auto
    stream_until(core, lambda: core.switcher.unit.code == "MFFFF")
    assert core.switcher.pcs == 1


@pytest.mark.parametrize(
    ("shown", "leading", "lines"),
    [
        (("MMMMM", "MFFFF", "MMMFF"), ("MFFFF", "MMMMM", "MMMFF"), ("MMMMM", "MFFFF", "MMMFF")),
        (("MMMMM", "MFFFF", "MMMFF"), ("MFFFF", "FMFFF", "MMMMM"), ("MMMMM", "MFFFF", "FMFFF")),
        (("…", "…", "…"), ("MFFFF", "MMMMM", "MMMFF"), ("MFFFF", "MMMMM", "MMMFF")),
        ((), ("MMMMM", "MFFFF"), ("MMMMM", "MFFFF")),
    ],
)
def test_the_posterior_plot_keeps_a_units_line_while_the_ranking_changes(
    shown: tuple[str, ...], leading: tuple[str, ...], lines: tuple[str, ...]
) -> None:
    # A change of lines rebuilds the browser's plot: only a unit entering the top three
    # may cause one, taking the line of the unit that left.
    from app.dashboard.panels.synergy_parts import stable_slots

    assert stable_slots(shown, leading) == lines


def test_auto_takes_each_units_pcs_from_the_scene_plan() -> None:
    """In the scissors scene the plan grasps with 6 PCs (the paper's 2 drop the scissors
    here): automatic selection grasps with as many, and keeps the FDMS's 4."""
    with teleop_core("scissors", plan=TaskPlan.for_scene("scissors")) as core:
        core.select_synergy(AUTO)
        assert core.switcher.unit.code == "MMMMM" and core.switcher.pcs == 6
        assert core.auto_mode.auto.pcs_for("MMMFF") == 4
