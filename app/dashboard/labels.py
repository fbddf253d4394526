"""How the dashboard names a synergy selection (dropdowns, status and pending lines)."""

from __future__ import annotations

from app.dashboard.auto import AUTO
from app.dashboard.phases import BY_PHASE


def synergy_label(name: str, n_fingers: int = 5) -> str:
    """Dropdown text of a synergy selection (``n_fingers``: the hand's)."""
    if name == "grasp":
        return f"Grasp synergy ({'M' * n_fingers})"
    if name == BY_PHASE:
        return "By task phase (switching)"
    if name == AUTO:
        return "Auto (Markov)"
    if name.startswith("fdms:"):
        return f"FDMS {name[5:]}"
    if name.startswith("task:"):
        return f"Task synergy: {name[5:]}"
    return name
