"""``fdms info REC``: what a recording holds, and whether it was recovered after a crash."""

from __future__ import annotations

import argparse
from datetime import datetime, timezone

from app.commands.common import print_json
from app.mcapfile.reader import raw_info
from app.mcapfile.scan import scan_mcap
from app.mcapfile.schemas import EVENTS

# A rate is shown only where it means something: a stream, not sparse events, and
# enough of it (two messages logged at the same instant would make a huge "rate").
RATE_MIN_MESSAGES = 2
RATE_MIN_SPAN_S = 0.5
NO_RATE_TOPICS = (EVENTS,)


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "info",
        help="summarise a recording (channels, message counts, times)",
        description="Summarise an MCAP recording: every channel with its message count "
        "(and rate, for streams), the session metadata and the attachments. A file cut "
        "short by a crash is read up to its last complete chunk and reported as "
        "recovered. JSON: {path, recovered, channels: {topic: {messages, first_log_time, "
        "last_log_time}}}, log times in ns since the Unix epoch (null for a channel "
        "without messages).",
    )
    parser.add_argument("recording", metavar="REC", help="an .mcap recording")
    parser.add_argument("--format", choices=("text", "json"), default="text", help="output format")
    parser.set_defaults(func=run)


def _utc(ns: int) -> str:
    return datetime.fromtimestamp(ns / 1e9, timezone.utc).isoformat(timespec="milliseconds")


def channel_rate(topic: str, channel: dict) -> float | None:
    """Messages per second of a stream channel; None where a rate means nothing."""
    n = channel["messages"]
    if topic in NO_RATE_TOPICS or n < RATE_MIN_MESSAGES:
        return None
    span = (channel["last_log_time"] - channel["first_log_time"]) / 1e9
    return (n - 1) / span if span >= RATE_MIN_SPAN_S else None


def run(args: argparse.Namespace) -> int:
    raw = scan_mcap(args.recording)
    info = raw_info(raw, args.recording)
    if args.format == "json":
        print_json(info)
        return 0
    print(f"{info['path']}  ({raw.library or 'unknown writer'})")
    if raw.recovered:
        print(f"recovered: {raw.problem}")
    channels = info["channels"]
    logged = [c for c in channels.values() if c["messages"]]
    if logged:
        first = min(c["first_log_time"] for c in logged)
        last = max(c["last_log_time"] for c in logged)
        print(f"start {_utc(first)}  duration {(last - first) / 1e9:.3f} s")
    else:
        print("no messages")
    width = max((len(t) for t in channels), default=5)
    for topic, c in channels.items():
        rate = channel_rate(topic, c)
        shown = f"  {rate:7.1f} Hz" if rate is not None else ""
        print(f"  {topic:<{width}}  {c['messages']:>8} messages{shown}")
    session = raw.metadata.get("fdms.session")
    if session:
        shown_keys = ("source", "scene", "synergy", "pcs", "version.fdms-teleop")
        print("  " + "  ".join(f"{k}={session[k]}" for k in shown_keys if session.get(k)))
    if raw.attachment_names:
        print("  attachments: " + ", ".join(raw.attachment_names))
    if raw.metadata_skipped or raw.attachments_skipped:  # bounded: app/mcapfile/scan.py
        print(
            f"  not read: {raw.metadata_skipped} metadata records, "
            f"{raw.attachments_skipped} attachments (past the limits, or repeated)"
        )
    return 0
