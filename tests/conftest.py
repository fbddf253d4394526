"""Suite-wide hygiene: signal dispositions do not leak from one test into the next;
and, with pytest-xdist, which tests may run at the same time.

A child process inherits an ignored signal across exec, and Python leaves SIGINT
ignored when it starts that way: one test that left SIGINT at SIG_IGN in the pytest
process made every later `fdms` subprocess deaf to Ctrl-C (the evaluation's and the
UDP pipe's Ctrl-C tests failed only in the whole run, never alone).
"""

from __future__ import annotations

import signal
import warnings
from collections.abc import Iterator

import pytest

# Shared fixtures, loaded here before any test module imports a helper from them (so
# pytest rewrites their asserts); a plugin's fixtures are the whole suite's anyway.
pytest_plugins = ("dashboard_fixtures", "grasp_fixtures")

_SESSION_SIGINT = signal.getsignal(signal.SIGINT)


def _put_sigint_back(where: str) -> None:
    if signal.getsignal(signal.SIGINT) is not _SESSION_SIGINT:
        warnings.warn(f"the SIGINT handler changed {where}; restored", stacklevel=2)
    # Set again even when Python's view is unchanged: a C library's own sigaction
    # (SIG_IGN) is not what signal.getsignal reports, and children inherit it.
    signal.signal(signal.SIGINT, _SESSION_SIGINT)
    # A blocked signal is inherited across fork and exec like an ignored one (a C
    # library that blocks signals in the calling thread would do it).
    if signal.SIGINT in signal.pthread_sigmask(signal.SIG_BLOCK, set()):
        warnings.warn(f"SIGINT was blocked {where}; unblocked", stacklevel=2)
        signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT})


@pytest.fixture(autouse=True)
def _restore_sigint(request: pytest.FixtureRequest) -> Iterator[None]:
    # Before each test too: a module fixture's teardown runs after the last test's own.
    _put_sigint_back(f"before {request.node.nodeid}")
    yield
    _put_sigint_back(f"in {request.node.nodeid}")


def as_from_a_terminal() -> None:
    """``preexec_fn`` for a child whose Ctrl-C a test sends: SIGINT at its default
    disposition and unblocked, as a shell starts a foreground command, whatever the
    pytest process inherited or a library did to it."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)
    signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT})


# The files whose tests drive a headless Chromium. Its WebGL is software: two at once on
# two cores starve each other (measured here: a newcomer's session 164 s alone, 534 s
# beside the dashboard's browser test), so they share one xdist worker, one at a time.
BROWSER_FILES = ("test_browser_", "test_camera_mediapipe.py")


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    """With ``--dist loadgroup``: a file's tests stay in one worker (its module fixtures
    are built once), and the browser files all in the same one."""
    if not config.pluginmanager.hasplugin("xdist"):
        return
    for item in items:
        name = item.path.name
        group = "browser" if name.startswith(BROWSER_FILES) else name
        item.add_marker(pytest.mark.xdist_group(group))
