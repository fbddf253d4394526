"""How the dashboard is opened in a headless Chromium: the browser test, the load
benchmark and the README screenshot all launch it the same way.

Software WebGL (SwiftShader) stands in for a GPU; the other flags keep a throwaway
profile from reaching the network or prompting.
"""

from __future__ import annotations

import shutil
from typing import Any

from synergies.errors import FdmsRuntimeError

CHROMIUM_ARGS: tuple[str, ...] = (
    "--no-sandbox",
    "--use-angle=swiftshader",
    "--enable-unsafe-swiftshader",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--no-first-run",
    "--no-default-browser-check",
)


def chromium_executable() -> str:
    """The chromium on PATH (playwright drives it; it downloads no browser of its own)."""
    path = shutil.which("chromium")
    if path is None:
        raise FdmsRuntimeError("no chromium on PATH: apt-get install -y chromium")
    return path


def launch_chromium(playwright: Any, *, executable: str | None = None) -> Any:
    """A headless Chromium launched the dashboard's way (``playwright``: the sync API)."""
    return playwright.chromium.launch(
        executable_path=executable or chromium_executable(), headless=True, args=list(CHROMIUM_ARGS)
    )


def launch_chromium_context(
    playwright: Any, profile: str, width: int, height: int, *, executable: str | None = None
) -> Any:
    """The same in a persistent context on the throwaway ``profile`` directory."""
    return playwright.chromium.launch_persistent_context(
        profile,
        executable_path=executable or chromium_executable(),
        headless=True,
        args=list(CHROMIUM_ARGS),
        viewport={"width": width, "height": height},
    )
