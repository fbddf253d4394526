"""The dashboard's live grasp analysis (app/dashboard/grasp.py) without a browser.

A real dashboard on loopback plays the switch demonstration. Nobody looks and nothing
records: no analysis at all. A reader (what a Grasp panel does every tick) turns it on,
at most 30 a second. Recording turns it on too, and the file gets ``/grasp/quality``.
"""

from __future__ import annotations

import json
import threading
from pathlib import Path

import numpy as np
from dashboard_fixtures import wait_until

from app.dashboard.app import Dashboard
from app.dashboard.grasp import GRASP_HZ, WATCH_S, arrow_colours, arrow_points
from app.mcapfile.metadata import SessionInfo
from app.mcapfile.scan import read_mcap
from app.mcapfile.schemas import GRASP_QUALITY

# From grasp_fixtures (a plugin of the whole suite, tests/conftest.py): switch_playing: the switch demonstration playing


def wait(seconds: float) -> None:
    threading.Event().wait(seconds)


def test_nobody_watching_means_no_analysis(switch_playing: Dashboard) -> None:
    monitor = switch_playing.grasp
    assert monitor is not None
    wait(2 * WATCH_S)
    assert monitor.samples == 0
    assert monitor.view().latest is None  # this read starts it


def test_a_reader_turns_it_on_at_most_30_a_second(switch_playing: Dashboard) -> None:
    monitor = switch_playing.grasp
    assert monitor is not None
    monitor.view()
    wait_until(lambda: monitor.view().latest is not None)
    before, t0 = monitor.samples, monitor.view().latest.time  # type: ignore[union-attr]
    for _ in range(20):  # a panel reads at 10 Hz
        monitor.view()
        wait(0.1)
    done = monitor.samples - before
    assert 1 <= done <= GRASP_HZ * 2 * 1.5 + 2  # ~2 s of reads: <= 30 a second (and slack)
    view = monitor.view()
    assert len(view.t) == len(view.epsilon) == len(view.slip_margin) >= 2
    assert view.latest is not None and view.latest.time >= t0
    # It stops once nobody reads.
    wait(WATCH_S + 0.5)
    idle = monitor.samples
    wait(WATCH_S)
    assert monitor.samples - idle <= 1


def test_arrows_of_a_grasp(switch_playing: Dashboard) -> None:
    monitor = switch_playing.grasp
    assert monitor is not None

    def grasp() -> bool:
        latest = monitor.view().latest
        return latest is not None and latest.contacts >= 3

    wait_until(grasp)
    contacts = monitor.latest_contacts
    assert contacts is not None and contacts.count >= 3
    points, colours = arrow_points(contacts), arrow_colours(contacts)
    assert points.shape == (contacts.count, 2, 3) and colours.shape == (contacts.count, 3)
    # Heads on the contacts, tails outside along the normal, 12-40 mm long.
    assert (points[:, 1] == contacts.world_points.astype("float32")).all()
    direction = points[:, 1] - points[:, 0]
    assert (direction * contacts.world_normals).sum(axis=1).min() > 0
    lengths = np.linalg.norm(direction, axis=1)
    assert lengths.min() >= 0.012 - 1e-6 and lengths.max() <= 0.04 + 1e-6


def test_recording_turns_it_on_and_writes_grasp_quality(
    switch_playing: Dashboard, tmp_path: Path
) -> None:
    monitor = switch_playing.grasp
    assert monitor is not None
    wait(WATCH_S + 0.5)  # nobody reads any more
    path = tmp_path / "session.mcap"
    switch_playing.recorder.start(path, SessionInfo(scene="switch", source="synthetic:switch"))
    before = monitor.samples
    wait_until(lambda: monitor.samples >= before + 20)
    switch_playing.recorder.stop()
    payloads = [json.loads(m.data) for m in read_mcap(path).messages if m.topic == GRASP_QUALITY]
    assert len(payloads) >= 20
    assert {"t", "epsilon", "force_closure", "slip_margin", "contacts"} <= set(payloads[0])
