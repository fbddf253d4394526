"""The switch demonstration playing in its scene, for the Grasp panel's tests: the arm
follows the demonstration and the hand grasps and lifts the switch (``synthetic:switch``)."""

from __future__ import annotations

from collections.abc import Iterator

import pytest

from app.dashboard.app import Dashboard
from app.dashboard.config import DashboardConfig


@pytest.fixture(scope="module")
def dashboard() -> Iterator[Dashboard]:
    app = Dashboard(DashboardConfig(port=0, scene="switch", source="synthetic:switch"))
    app.start()
    yield app
    app.stop()
