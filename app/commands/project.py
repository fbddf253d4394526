"""``fdms project``: the glove -> synergy -> hand-target pipeline, headless.

One JSON line per target ``{"t", "target": {joint: rad}, "coords": [...]}`` (or the
same as JointState datagrams / an LSL outlet with ``--out``), then one summary line
``{"summary": {"received", "accepted", "dropped": {reason: n}, "latency_ms"}}``.
Stream lost / recovered is reported on stderr; bad input never stops the pipe.
"""

from __future__ import annotations

import argparse
import json
import sys
import time

from app.streams.base import QueueSource
from app.streams.calibration import Calibration
from app.streams.outputs import OUTPUT_SYNTAX, JsonlSink, TargetSink, open_sink
from app.streams.pipeline import Pipeline
from app.streams.registry import open_source
from app.streams.retarget import RetargetMap
from app.streams.spec import parse_source_spec
from synergies.database import SynergyDatabase
from synergies.errors import FdmsError
from synergies.hand import HAND
from synergies.switching import SynergySwitcher


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "project",
        help="project a glove stream onto a synergy, headless (JSON lines)",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument(
        "--source",
        default="synthetic",
        help="sliders excluded; e.g. synthetic:switch, udp:9000, lsl:NAME, serial:DEV, cyberglove-wifi:49500",
    )
    p.add_argument("--db", help="synergy database file (default: built from the embedded data)")
    p.add_argument(
        "--synergy", default="grasp", help="grasp | fdms:UNIT | task:NAME (default grasp)"
    )
    p.add_argument("--pcs", type=int, default=2, help="number of principal components (default 2)")
    p.add_argument("--out", default="jsonl", help=f"where targets go: {OUTPUT_SYNTAX}")
    p.add_argument("--seconds", type=float, help="stop after T seconds (default: until Ctrl-C)")
    p.add_argument(
        "--calibration", help="calibration YAML (default: the glove's own or the default)"
    )
    p.add_argument("--retarget", help="retargeting map YAML (default: the standard map)")
    p.add_argument("--lowpass", type=float, help="low-pass cutoff on the retargeted posture, Hz")
    p.set_defaults(func=run)


def load_database(path: str | None) -> SynergyDatabase:
    if path:
        return SynergyDatabase.load(path)
    return SynergyDatabase.build_default()


def _report(text: str) -> None:
    print(f"fdms project: {text}", file=sys.stderr, flush=True)


def pump(source: QueueSource, pipeline: Pipeline, sink: TargetSink, seconds: float | None) -> None:
    """Project samples until ``seconds`` of wall time or of stream time have passed."""
    start = time.perf_counter()
    first_t: float | None = None
    seen_any = announced_lost = False
    while True:
        sample = source.read(timeout=0.05)
        if sample is not None:
            out = pipeline.process(sample)
            if out is not None:
                sink.send(out)
                first_t = out.t if first_t is None else first_t
                if seconds is not None and out.t - first_t >= seconds - 1e-9:
                    return
        lost = source.lost
        if not lost:
            if announced_lost:
                _report("stream recovered")
            seen_any, announced_lost = True, False
        elif seen_any and not announced_lost:
            _report("stream lost, holding the last posture")
            announced_lost = True
        if seconds is not None and time.perf_counter() - start >= seconds:
            return


def run(args: argparse.Namespace) -> int:
    spec = parse_source_spec(args.source)
    if args.seconds is not None and not args.seconds > 0:
        raise FdmsError(f"--seconds must be positive, got {args.seconds}")
    db = load_database(args.db)
    synergy = db.get(args.synergy)
    pcs = synergy.check_pcs(args.pcs)
    switcher = SynergySwitcher(db, synergy.name, pcs=pcs, posture=HAND.flat_posture())
    calibration = Calibration.load(args.calibration) if args.calibration else None
    retarget = RetargetMap.load(args.retarget) if args.retarget else None
    sink = open_sink(args.out)
    source = open_source(spec)
    pipeline = Pipeline.for_source(source, switcher, calibration, retarget, lowpass_hz=args.lowpass)
    interrupted = False
    try:
        pump(source, pipeline, sink, args.seconds)
    except KeyboardInterrupt:
        interrupted = True
    except BrokenPipeError:
        source.close()
        return 0
    finally:
        source.close()
    summary = pipeline.summary(source)
    # Samples still queued when we stopped were neither projected nor dropped.
    summary["received"] = int(summary["received"]) - source.stats().queued  # type: ignore[call-overload]
    try:
        sink.close()
        out = sys.stdout
        if not isinstance(sink, JsonlSink):
            _report(f"sent {pipeline.outputs} targets to {args.out}")
        out.write(json.dumps({"summary": summary}) + "\n")
        out.flush()
    except BrokenPipeError:
        return 0
    return 130 if interrupted else 0
