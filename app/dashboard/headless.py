"""How the dashboard is opened in a headless Chromium: the browser test, the load
benchmark and the README screenshot all launch it the same way.

Software WebGL (SwiftShader) stands in for a GPU; the other flags keep a throwaway
profile from reaching the network or prompting.
"""

from __future__ import annotations

import shutil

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
