"""What every tab's panels show alike, computed once per panel tick for all tabs.

The view loop refreshes each tab's panels in turn, ten times a second. A text or a
plot that is the same in every tab (the task status, the stream's figures, the traces'
history, the grasp's line and plot) was computed again for each tab, so each extra tab
cost the server that work once more (bench/load.py, ``cpu_8_over_1``).
``SharedViews.get`` computes it for the first tab of a tick and hands the other tabs
the same value.

A value is reused only in the panel tick it was computed in (the view loop calls
``new_tick``), no longer than ``max_age_s`` (a view loop held up does not leave a
value standing), and, when the caller names one, for the same ``version`` of what it
depends on. Panels read the values and never change them; one value per slot is kept.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Hashable
from typing import Any, TypeVar

T = TypeVar("T")


class SharedViews:
    def __init__(self, max_age_s: float) -> None:
        self.max_age_s = max_age_s
        self.tick = 0
        self._slots: dict[str, tuple[int, float, Hashable, Any]] = {}
        self.computed = 0  # how many values were computed (the other reads were shared)

    def new_tick(self) -> None:
        """A panel tick begins: every value is computed afresh from now on."""
        self.tick += 1

    def get(
        self,
        slot: str,
        compute: Callable[[], T],
        version: Hashable = None,
        *,
        fresh: bool = False,
    ) -> T:
        """``compute()``, or the value computed for ``slot`` (and ``version``) in this
        tick. ``fresh``: compute now (after an action) and share that. Any thread: at
        worst two tabs compute the same value."""
        now = time.perf_counter()
        entry = self._slots.get(slot)
        if (
            not fresh
            and entry is not None
            and entry[0] == self.tick
            and entry[2] == version
            and now - entry[1] <= self.max_age_s
        ):
            return entry[3]  # type: ignore[no-any-return]
        value = compute()
        self._slots[slot] = (self.tick, now, version, value)
        self.computed += 1
        return value


NOT_SHARED = SharedViews(-1.0)  # computes every time: panels built without a dashboard
