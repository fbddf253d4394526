"""Opening a source off the GUI thread: "Opening…" at once, the source when it is ready.

Opening an LSL stream waits for it to be found (seconds), a serial port or a
recording can fail in many ways; none of that may hold up the tab or the live loop.
``SourceOpener.open`` parses the spec at once (a typo is refused immediately), then
opens it in a worker thread and installs it in the core. Every failure, whatever it
is, becomes one notification to the tab that asked; one open runs at a time.

What a tab may open passes ``tab_source`` first: a ``recording:PATH`` (or a
``video:PATH`` for the camera source) only from the recordings directory (or one
given with ``fdms serve --allow-recordings-from``), links
and ``..`` resolved, so a tab cannot make the server read any other file. The
operator's own ``fdms serve --source`` and the other commands read any path.
"""

from __future__ import annotations

import os
import threading
from collections.abc import Callable, Sequence
from pathlib import Path

from app.dashboard.core import TeleopCore
from app.streams.exposure import print_warning, source_exposure_warning
from app.streams.registry import open_source
from app.streams.spec import SourceSpec, parse_source_spec
from synergies.errors import FdmsError, FdmsRuntimeError, first_line

Notify = Callable[[str, str], None]


class OutsideRecordingsError(FdmsError):
    """A tab asked to replay a file outside the directories it may replay from."""


def tab_source(text: str, recording_dirs: Sequence[Path]) -> SourceSpec:
    """The source a tab asked for, parsed; a ``recording:PATH`` or ``video:PATH`` (or a
    camera's ``calibration=PATH``) whose real path (links, ``..`` and relative parts
    resolved) is outside every one of ``recording_dirs`` (resolved too) is refused
    with one line. The check is on the path as it is now:
    a tab cannot create links; the operator's own directories are trusted."""
    if "\0" in text:
        raise FdmsError("a source name cannot contain a NUL character")
    spec = parse_source_spec(text)  # FdmsError at once: the tab's notification
    paths = [spec.target] if spec.kind in ("recording", "video") else []  # kinds reading a file
    if spec.kind in ("camera", "video") and "calibration" in spec.options:
        paths.append(spec.options["calibration"])  # a keypoint calibration YAML
    for path in paths:
        _check_inside(path, recording_dirs)
    return spec


def _check_inside(path: str, recording_dirs: Sequence[Path]) -> None:
    try:
        real = Path(path).resolve()
        allowed = [d.resolve() for d in recording_dirs]
    except (OSError, RuntimeError) as err:  # RuntimeError: a link loop
        raise OutsideRecordingsError(f"{path[:100]!r}: cannot resolve it ({err})") from None
    if not any(real.is_relative_to(d) for d in allowed):
        named = Path(os.path.abspath(path))  # ".." folded, links not followed
        link = any(named.is_relative_to(os.path.abspath(d)) for d in recording_dirs)
        shown = ", ".join(str(d) for d in recording_dirs) or "none"
        raise OutsideRecordingsError(
            f"{path[:100]!r} {'links' if link else 'is'} outside the recordings "
            f"directory ({shown}); a tab replays only from there "
            "(fdms serve --allow-recordings-from DIR adds one)"
        )


class SourceOpener:
    def __init__(self, core: TeleopCore, on_change: Callable[[], None]) -> None:
        self.core = core
        self.on_change = on_change  # redraw every tab (the "Opening…" line)
        self.opening: str | None = None
        self._lock = threading.Lock()
        self._thread: threading.Thread | None = None

    def open(
        self, spec: SourceSpec, notify: Notify, on_error: Callable[[BaseException], None]
    ) -> None:
        """Start opening ``spec`` (from ``tab_source``); ``notify(title, body)`` reaches
        the asking tab."""
        with self._lock:
            if self.opening is not None:
                raise FdmsError(f"still opening {self.opening}; wait for it first")
            self.opening = str(spec)
            thread = threading.Thread(
                target=self._open, args=(spec, notify, on_error), name="fdms-source-open"
            )
            self._thread = thread
        warning = source_exposure_warning(spec)
        if warning:
            print_warning(warning)  # the operator's terminal, as for the command line
            notify("Reachable from other machines", warning.removeprefix("warning: "))
        self.on_change()
        thread.start()

    def _open(
        self, spec: SourceSpec, notify: Notify, on_error: Callable[[BaseException], None]
    ) -> None:
        try:
            source = open_source(spec) if spec.is_stream else None
            self.core.install_source(spec, source)
        # FdmsRuntimeError: the world failing (a device that is no glove, a busy port):
        # one line in the tab, like bad input, not a bug's traceback.
        except (FdmsError, FdmsRuntimeError, OSError, ValueError) as err:
            notify(f"Cannot open {spec}", first_line(err))
        except Exception as err:  # a bug: this tab's error report, not a dead thread
            on_error(err)
        finally:
            with self._lock:
                self.opening = None
            self.on_change()

    def join(self) -> None:
        with self._lock:
            thread = self._thread
        if thread is not None:
            thread.join()
