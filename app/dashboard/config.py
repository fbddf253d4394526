"""What ``fdms serve`` was asked to run."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

DEFAULT_HOST = "127.0.0.1"
DEFAULT_PORT = 8080
DEFAULT_SCENE = "switch"
DEFAULT_PRESETS_DIR = Path("presets")

SCENE_HZ = 60.0  # browser scene updates; independent of the physics rate
CONTROL_HZ = 100.0  # glove polling and hand targets, the CyberGlove's rate
PANEL_HZ = 10.0  # live numbers, slider mirrors and plots
DEFAULT_MAX_UPLOAD_MB = 512
DEFAULT_MAX_TABS = 16  # open tabs (websockets); one more is refused


@dataclass(frozen=True)
class DashboardConfig:
    host: str = DEFAULT_HOST
    port: int = DEFAULT_PORT  # 0: any free port (tests)
    scene: str = DEFAULT_SCENE
    source: str | None = None  # None: the scene's own demonstration (default_source)
    db_path: Path | None = None  # None: the database built from the embedded data
    task_path: Path | None = None  # None: the scene's built-in task plan
    scene_hz: float = SCENE_HZ
    control_hz: float = CONTROL_HZ
    panel_hz: float = PANEL_HZ
    recordings_dir: Path = Path("recordings")
    allow_recordings_from: tuple[Path, ...] = ()  # more directories a tab may replay from
    verbose: bool = False
    token: str | None = None  # None: none on loopback, a generated one elsewhere
    allowed_origins: tuple[str, ...] = ()  # besides the page's own origin
    max_upload_mb: int = DEFAULT_MAX_UPLOAD_MB
    foxglove: tuple[str, int] | None = None  # (host, port) of the live Foxglove view, if any
    hand: Path | None = None  # a hand file (docs/hands.md); None: the paper's hand
    max_tabs: int = DEFAULT_MAX_TABS  # open browser tabs; one more is refused
    presets_dir: Path = DEFAULT_PRESETS_DIR  # where the Presets panel saves and loads

    @property
    def start_source(self) -> str:
        """The source at start: the one given, else the scene's own demonstration."""
        return self.source if self.source is not None else default_source(self.scene)


def default_source(scene: str) -> str:
    """``synthetic:<scene>`` for a task scene (its demonstration, with its arm path),
    ``synthetic:grasps`` for a scene without a task (the 33 grasps in the air)."""
    from app.streams.spec import SCENARIOS

    return f"synthetic:{scene}" if scene in SCENARIOS and scene != "grasps" else "synthetic:grasps"
