"""The switch demonstration playing in its scene, for the Grasp panel's tests: the arm
follows the demonstration and the hand grasps and lifts the switch (``synthetic:switch``).

Named ``switch_playing``, not ``dashboard``: ``pytest_plugins`` are global, and
``dashboard_fixtures`` has a ``dashboard`` of its own (which one a test got depended
on which modules the run collected)."""

from __future__ import annotations

from collections.abc import Iterator

import pytest

from app.dashboard.app import Dashboard
from app.dashboard.config import DashboardConfig


@pytest.fixture(scope="module")
def switch_playing() -> Iterator[Dashboard]:
    app = Dashboard(DashboardConfig(port=0, scene="switch", source="synthetic:switch"))
    app.start()
    yield app
    app.stop()
