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
        signal.signal(signal.SIGINT, _SESSION_SIGINT)


@pytest.fixture(autouse=True)
def _restore_sigint(request: pytest.FixtureRequest) -> Iterator[None]:
    # Before each test too: a module fixture's teardown runs after the last test's own.
    _put_sigint_back(f"before {request.node.nodeid}")
    yield
    _put_sigint_back(f"in {request.node.nodeid}")
