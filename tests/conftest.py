"""Suite-wide hygiene: signal dispositions do not leak from one test into the next.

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
