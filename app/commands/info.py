"""``fdms info REC``: what a recording holds, and whether it was recovered after a crash."""

from __future__ import annotations

import argparse
from datetime import datetime, timezone

from app.commands.common import print_json
from app.recording.reader import recording_info
from app.recording.scan import read_mcap


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "info",
        help="summarise a recording (channels, message counts, times)",
        description="Summarise an MCAP recording. A file cut short by a crash is read up "
        "to its last complete chunk and reported as recovered. JSON: {path, recovered, "
        "channels: {topic: {messages, first_log_time, last_log_time}}}, log times in ns "
        "since the Unix epoch.",
    )
    parser.add_argument("recording", metavar="REC", help="an .mcap recording")
    parser.add_argument("--format", choices=("text", "json"), default="text")
    parser.set_defaults(func=run)


def _utc(ns: int) -> str:
    return datetime.fromtimestamp(ns / 1e9, timezone.utc).isoformat(timespec="milliseconds")


def run(args: argparse.Namespace) -> int:
    if args.format == "json":
        print_json(recording_info(args.recording))
        return 0
    raw = read_mcap(args.recording)
    info = recording_info(args.recording)
    print(f"{info['path']}  ({raw.library or 'unknown writer'})")
    if raw.recovered:
        print(f"recovered: {raw.problem}")
    channels = info["channels"]
    if channels:
        first = min(c["first_log_time"] for c in channels.values())
        last = max(c["last_log_time"] for c in channels.values())
        print(f"start {_utc(first)}  duration {(last - first) / 1e9:.3f} s")
    width = max((len(t) for t in channels), default=5)
    for topic, c in channels.items():
        span = (c["last_log_time"] - c["first_log_time"]) / 1e9
        rate = (c["messages"] - 1) / span if span > 0 else 0.0
        print(f"  {topic:<{width}}  {c['messages']:>8} messages  {rate:7.1f} Hz")
    session = raw.metadata.get("fdms.session")
    if session:
        shown = ("source", "scene", "synergy", "pcs", "version.fdms-teleop")
        print("  " + "  ".join(f"{k}={session[k]}" for k in shown if session.get(k)))
    if raw.attachments:
        print("  attachments: " + ", ".join(a.name for a in raw.attachments))
    return 0
