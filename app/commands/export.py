"""``fdms export REC --to csv|npz -o OUT``: a recording as CSV files or one NPZ.

``--to`` names the file type written; ``--format`` is kept as an alias of it (every
other command's ``--format`` picks how its report is printed, text or JSON)."""

from __future__ import annotations

import argparse
import sys

from app.mcapfile.reader import load_recording
from app.recording.export import EXPORT_FORMATS, export_recording


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "export",
        help="export a recording to CSV or NPZ",
        description="Export an MCAP recording. csv: OUT is a directory (an existing one, "
        "or a name without a file suffix) with one CSV per topic, or, for a single topic, "
        "a .csv file; npz: OUT is one .npz archive with <topic>.<field> arrays. Without "
        "--topic every channel that has messages is exported; a channel without messages "
        "is an error. A file the export would write that exists already is replaced only "
        "with --overwrite; an export that fails replaces none and leaves no part of its "
        "output. A truncated recording is exported up to its last complete "
        "chunk, with a warning.",
    )
    parser.add_argument("recording", metavar="REC", help="an .mcap recording")
    parser.add_argument(
        "--to",
        "--format",
        dest="to",
        choices=EXPORT_FORMATS,
        required=True,
        help="file type to write (--format: the former name, still accepted)",
    )
    parser.add_argument(
        "-o", "--output", metavar="OUT", required=True, help="directory, .csv or .npz file"
    )
    parser.add_argument(
        "--topic", action="append", metavar="TOPIC", help="export only this topic (repeatable)"
    )
    parser.add_argument(
        "--overwrite", action="store_true", help="replace output files that exist already"
    )
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    recording = load_recording(args.recording)
    written = export_recording(
        recording, args.output, args.to, args.topic, overwrite=args.overwrite
    )
    if recording.recovered:  # after the export: a refused export stays one line
        print(f"fdms export: warning: {recording.path}: {recording.problem}", file=sys.stderr)
    for path in written:
        print(path)
    return 0
