"""How the dashboard names a synergy selection (dropdowns, status and pending lines)."""

from __future__ import annotations

from app.dashboard.auto import AUTO
from app.dashboard.phases import BY_PHASE


def synergy_label(name: str) -> str:
    """Dropdown text of a synergy selection."""
    if name == "grasp":
        return "Grasp synergy (MMMMM)"
    if name == BY_PHASE:
        return "By task phase (switching)"
    if name == AUTO:
        return "Auto (Markov)"
    if name.startswith("fdms:"):
        return f"FDMS {name[5:]}"
    if name.startswith("task:"):
        return f"Task synergy: {name[5:]}"
    return name
