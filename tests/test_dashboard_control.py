"""The single-controller lock: who may move the hand when several tabs are open."""

from __future__ import annotations

import threading

from app.dashboard.control import ControlLock, ControlState


def test_first_client_controls_others_view() -> None:
    lock = ControlLock()
    lock.connect(1, "tab A")
    lock.connect(2, "tab B")
    assert lock.is_controller(1)
    assert not lock.is_controller(2)
    assert lock.state.describe_for(2) == "View only: tab A controls the hand."
    assert "You control" in lock.state.describe_for(1)


def test_viewer_cannot_take_while_held() -> None:
    lock = ControlLock()
    lock.connect(1)
    lock.connect(2)
    assert not lock.take(2)
    assert lock.is_controller(1)


def test_take_after_release() -> None:
    lock = ControlLock()
    lock.connect(1)
    lock.connect(2)
    assert not lock.release(2)  # a viewer cannot release someone else's control
    assert lock.release(1)
    assert lock.state.controller_id is None
    assert not lock.is_controller(1)
    assert lock.take(2)
    assert lock.is_controller(2)
    assert not lock.take(1)


def test_disconnect_frees_control_but_does_not_hand_it_over() -> None:
    lock = ControlLock()
    lock.connect(1)
    lock.connect(2)
    lock.disconnect(1)
    # A viewer tab must decide to drive the robot; it does not inherit control.
    assert lock.state.controller_id is None
    assert not lock.is_controller(2)
    assert lock.take(2)


def test_lone_client_after_reload_takes_control() -> None:
    lock = ControlLock()
    lock.connect(1)
    lock.disconnect(1)
    lock.connect(2)
    assert lock.is_controller(2)


def test_unknown_client_cannot_take() -> None:
    lock = ControlLock()
    lock.connect(1)
    lock.release(1)
    assert not lock.take(99)
    assert not lock.is_controller(None)


def test_listeners_see_every_change() -> None:
    lock = ControlLock()
    seen: list[ControlState] = []
    lock.on_change(seen.append)
    lock.connect(1, "a")
    lock.connect(2, "b")  # no change: 1 still controls
    lock.release(1)
    lock.take(2)
    lock.disconnect(2)
    assert [s.controller_id for s in seen] == [1, None, 2, None]
    assert seen[2].controller_label == "b"


def test_concurrent_takes_give_exactly_one_controller() -> None:
    lock = ControlLock()
    for client in range(20):
        lock.connect(client)
    lock.release(0)
    barrier = threading.Barrier(20)
    winners: list[int] = []
    guard = threading.Lock()

    def contend(client: int) -> None:
        barrier.wait()
        if lock.take(client):
            with guard:
                winners.append(client)

    threads = [threading.Thread(target=contend, args=(c,)) for c in range(20)]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    assert len(winners) == 1
    assert lock.state.controller_id == winners[0]
