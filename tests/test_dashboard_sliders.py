"""The PC sliders across synergy switches, on the wire of two real tabs (a controller
and a viewer, raw websocket clients on loopback): a switch re-ranges the sliders already
built and hides the spare ones; no slider is ever removed.

Why: the browser's viser client applies one frame's GUI updates after that frame's
removals, so every value already sent to a removed slider logged "Tried to update
non-existent component" (``app.dashboard.viser_sliders``; the browser itself is in
``test_browser_console``).
"""

from __future__ import annotations

from typing import Any

import pytest
from dashboard_fixtures import wait_until
from raw_tab import RawTab

from app.dashboard.app import Dashboard

# From dashboard_fixtures (a plugin of the whole suite, tests/conftest.py): recordings, dashboard, tabs


def slider_state(tab: RawTab) -> dict[str, dict[str, Any]]:
    """Each PC slider's props as the tab holds them now (its creation, then its updates)."""
    messages = tab.messages[: tab.mark()]
    by_uuid: dict[str, dict[str, Any]] = {}
    for m in messages:
        label = m.get("props", {}).get("label", "")
        if m["type"] == "GuiSliderMessage" and label.startswith("PC") and label[2:].isdigit():
            assert m["uuid"] not in by_uuid
            by_uuid[m["uuid"]] = {**m["props"], "value": m["value"]}
        elif m["type"] == "GuiUpdateMessage" and m["uuid"] in by_uuid:
            by_uuid[m["uuid"]].update(m["updates"])
        elif m["type"] == "GuiRemoveMessage":
            assert m["uuid"] not in by_uuid, f"slider {by_uuid[m['uuid']]['label']} removed"
    return {props["label"]: props for props in by_uuid.values()}


def shown(tab: RawTab) -> dict[str, dict[str, Any]]:
    return {label: p for label, p in slider_state(tab).items() if p["visible"]}


def test_a_switch_reranges_the_sliders_and_removes_none(
    dashboard: Dashboard, tabs: tuple[RawTab, RawTab]
) -> None:
    controller, viewer = tabs
    core = dashboard.core
    assert core is not None

    def matches_core(tab: RawTab) -> bool:
        """The tab shows PC1..PCk of the active synergy, each with its ±3√λ range."""
        ranges = core.synergy_view().coord_ranges
        now = shown(tab)
        return sorted(now) == [f"PC{i + 1}" for i in range(len(ranges))] and all(
            now[f"PC{i + 1}"]["max"] == pytest.approx(limit)
            and now[f"PC{i + 1}"]["min"] == pytest.approx(-limit)
            and [mark["value"] for mark in now[f"PC{i + 1}"]["_marks"]]
            == pytest.approx([-limit, 0.0, limit])
            for i, limit in enumerate(ranges)
        )

    wait_until(lambda: matches_core(controller) and matches_core(viewer))
    controller.set_value("PCs", 4)
    wait_until(lambda: core.switcher.pcs == 4)
    wait_until(lambda: matches_core(controller) and matches_core(viewer))
    before = core.synergy_view().coord_ranges.copy()
    controller.set_value("Ring", "F")  # another synergy: every range changes
    wait_until(lambda: core.synergy_view().unit == "MMMFM")
    assert len(core.synergy_view().coord_ranges) == 4
    assert core.synergy_view().coord_ranges[0] != pytest.approx(before[0])
    wait_until(lambda: matches_core(controller) and matches_core(viewer))
    controller.set_value("PCs", 2)
    wait_until(lambda: core.switcher.pcs == 2)
    wait_until(lambda: matches_core(controller) and matches_core(viewer))
    for tab in tabs:
        # PC3 and PC4 are hidden, kept for the next synergy with more PCs.
        assert sorted(slider_state(tab)) == ["PC1", "PC2", "PC3", "PC4"]
