"""``fdms serve``: the browser dashboard over the MuJoCo simulation.

With no arguments it runs the switch scene, driven by the synthetic CyberGlove on the
embedded data, on http://127.0.0.1:8080. A busy port is an error (exit 1), never a
silent move to another port; a non-loopback ``--host`` prints a warning and requires
an access token (generated unless ``--token`` gives one, printed in the URL). The page
and the websocket accept only their own origin (plus ``--allow-origin``). See
docs/security.md.
"""

from __future__ import annotations

import argparse
import signal
import sys
import threading
from pathlib import Path

from app.commands.common import add_hand_argument
from app.dashboard.config import (
    DEFAULT_HOST,
    DEFAULT_MAX_TABS,
    DEFAULT_MAX_UPLOAD_MB,
    DEFAULT_PORT,
    DEFAULT_SCENE,
    DashboardConfig,
)
from app.streams.spec import KIND_SYNTAX
from synergies.errors import FdmsError


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "serve",
        help="browser dashboard: 3D hand, M/F toggles, PC sliders, live glove projection",
        description="Start the browser dashboard: the hand and arm in 3D, per-finger M/F "
        "toggles that rebuild the FDMS live, PC sliders, and glove streams projected in "
        "real time. With no arguments: the switch scene and the synthetic glove on the "
        "embedded data, on http://127.0.0.1:8080. A busy port is an error (exit 1), never "
        "a silent move to another port; a non-loopback --host prints a warning.",
    )
    parser.add_argument(
        "--host",
        default=DEFAULT_HOST,
        help=f"address to listen on (default {DEFAULT_HOST}; anything else is reachable from other machines)",
    )
    parser.add_argument(
        "--port", type=int, default=DEFAULT_PORT, help=f"port (default {DEFAULT_PORT})"
    )
    parser.add_argument(
        "--scene",
        default=None,
        help=f"simulation scene (default {DEFAULT_SCENE}; with --hand another than the "
        "paper's: bare, its only scene)",
    )
    parser.add_argument(
        "--source",
        default=None,
        help="input at start (default synthetic:SCENE, the scene's own demonstration with "
        f"its arm path; synthetic:grasps for bare); one of: {', '.join(KIND_SYNTAX.values())}",
    )
    parser.add_argument(
        "--db", type=Path, default=None, help="synergy database YAML (default: embedded data)"
    )
    parser.add_argument(
        "--task", type=Path, default=None, help="task plan YAML for 'by task phase'"
    )
    parser.add_argument(
        "--token",
        default=None,
        help="access token required on the page and websocket (default: none on loopback, "
        "a new random one otherwise; off loopback there is always one)",
    )
    parser.add_argument(
        "--allow-origin",
        action="append",
        default=[],
        metavar="ORIGIN",
        help="also accept websockets from this origin, e.g. https://proxy.example:443 "
        "(repeatable; default: only the page's own origin)",
    )
    parser.add_argument(
        "--max-upload-mb",
        type=int,
        default=DEFAULT_MAX_UPLOAD_MB,
        help=f"largest recording a tab may upload or download, MB (default {DEFAULT_MAX_UPLOAD_MB})",
    )
    parser.add_argument(
        "--max-tabs",
        type=int,
        default=DEFAULT_MAX_TABS,
        help=f"browser tabs open at once; one more is refused (default {DEFAULT_MAX_TABS})",
    )
    parser.add_argument(
        "--allow-recordings-from",
        action="append",
        default=[],
        type=Path,
        metavar="DIR",
        help="also let tabs replay recordings from DIR (repeatable; default: only "
        "recordings/, links resolved)",
    )
    parser.add_argument(
        "--foxglove",
        nargs="?",
        const="",
        default=None,
        metavar="[HOST:]PORT",
        help="also publish the recording's channels live for Foxglove (a read-only "
        "websocket; default 127.0.0.1:8765; needs pip install -e .[foxglove])",
    )
    add_hand_argument(parser)
    parser.set_defaults(func=run)


def _foxglove_address(text: str | None) -> tuple[str, int] | None:
    """``--foxglove``'s (host, port); the SDK is checked here, before anything binds."""
    if text is None:
        return None
    from app.recording.live_foxglove import import_sdk, parse_address

    address = parse_address(text, f"--foxglove {text}".rstrip())
    import_sdk()  # not installed: one line naming the extra, exit 2
    return address


def run(args: argparse.Namespace) -> int:
    if not 0 <= args.port <= 65535:
        raise FdmsError(f"--port {args.port}: must be in 0..65535 (0 picks a free port)")
    if args.max_upload_mb < 1:
        raise FdmsError(f"--max-upload-mb {args.max_upload_mb}: must be at least 1")
    if args.max_tabs < 1:
        raise FdmsError(f"--max-tabs {args.max_tabs}: must be at least 1")
    if args.token is not None and (len(args.token) < 8 or not args.token.isprintable()):
        raise FdmsError("--token: at least 8 printable characters")
    for origin in args.allow_origin:
        if not origin.startswith(("http://", "https://")) or origin.count("/") != 2:
            raise FdmsError(f"--allow-origin {origin!r}: expected scheme://host[:port]")
    for folder in args.allow_recordings_from:
        if not folder.is_dir():
            raise FdmsError(f"--allow-recordings-from {folder}: not a directory")
    foxglove = _foxglove_address(args.foxglove)
    from app.dashboard.app import Dashboard
    from app.dashboard.server import exposure_warning
    from app.recording.live_foxglove import exposure_warning as foxglove_exposure_warning
    from app.streams.exposure import print_warning, source_exposure_warning
    from app.streams.spec import parse_source_spec

    scene = args.scene
    if scene is None:
        # Another hand has one scene, its bare one; the paper's hand starts in the task.
        from hand_assets.handfile import BUILTIN_HANDS

        paper = args.hand is None or args.hand == "paper"
        if not paper and args.hand not in BUILTIN_HANDS:
            from app.commands.common import load_hand_argument

            loaded = load_hand_argument(args)  # a bad file: one line here
            paper = loaded is not None and loaded.is_paper
        scene = DEFAULT_SCENE if paper else "bare"
    config = DashboardConfig(
        host=args.host,
        port=args.port,
        scene=scene,
        source=args.source,
        db_path=args.db,
        task_path=args.task,
        token=args.token,
        allowed_origins=tuple(args.allow_origin),
        max_upload_mb=args.max_upload_mb,
        allow_recordings_from=tuple(args.allow_recordings_from),
        foxglove=foxglove,
        hand=None if args.hand is None else Path(args.hand),
        max_tabs=args.max_tabs,
    )
    dashboard = Dashboard(config)  # bad scene / db / task / source syntax: exit 2 here
    warning = exposure_warning(config.host, config.port)
    print_warning(warning)
    print_warning(source_exposure_warning(parse_source_spec(config.start_source)))
    if foxglove is not None:
        print_warning(foxglove_exposure_warning(*foxglove))
    dashboard.start()  # busy port or unavailable source: FdmsRuntimeError, exit 1
    print(
        f"fdms dashboard: {dashboard.url}  (scene {config.scene}, source {config.start_source}"
        + (f", hand {dashboard.inputs.hand.name}" if dashboard.inputs.hand is not None else "")
        + "; Ctrl-C to stop)"
    )
    if dashboard.foxglove is not None:
        print(f"fdms foxglove: {dashboard.foxglove.url}  (read-only live view)")
    sys.stdout.flush()
    stop = threading.Event()
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    try:
        while not stop.wait(0.5):
            pass
    except KeyboardInterrupt:
        pass
    finally:
        dashboard.stop()
    return 0
