"""``fdms project``: the glove -> synergy -> hand-target pipeline, headless.

One JSON line per target ``{"t", "target": {joint: rad}, "coords": [...]}`` (plus
``"unit"`` and ``"unit_p"`` with ``--synergy auto``: automatic FDMS selection) (or the
same as JointState datagrams / an LSL outlet with ``--out``; ``--out foxglove:PORT``
publishes a recording's channels live for Foxglove instead), then one summary line
``{"summary": {"received", "accepted", "dropped": {reason: n}, "latency_ms"}}``.
Stream lost / recovered is reported on stderr; bad input never stops the pipe.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time

from app.commands.common import add_hand_argument, hand_description, load_hand_argument
from app.recording.live import process_sample
from app.recording.live_foxglove import SYNTAX as FOXGLOVE_SYNTAX
from app.recording.live_foxglove import FoxgloveLive, import_sdk, output_address
from app.recording.live_foxglove import exposure_warning as foxglove_exposure_warning
from app.streams.base import QueueSource, SourceStoppedError
from app.streams.calibration import Calibration
from app.streams.exposure import output_exposure_warning, print_warning, source_exposure_warning
from app.streams.filters import check_cutoff
from app.streams.outputs import (
    OUTPUT_SYNTAX,
    JsonlSink,
    TargetSink,
    open_sink,
    output_rate_hz,
    parse_output,
)
from app.streams.pipeline import Pipeline
from app.streams.registry import open_source
from app.streams.retarget import RetargetMap
from app.streams.spec import parse_source_spec
from synergies.auto import AutoSwitcher
from synergies.database import SynergyDatabase
from synergies.errors import FdmsError
from synergies.hand import HAND, HandDescription
from synergies.switching import SynergySwitcher
from synergies.synergy import Synergy

DESCRIPTION = """\
Project a glove stream onto a synergy, headless: every sample is calibrated,
retargeted to the 10 hand joints, (optionally low-pass filtered) and projected onto
the active synergy's first K PCs, the fixed fingers locked. With --hand FILE the
retargeted (human) posture is first mapped onto that robot hand's joints by its hand
file, and the synergy, the targets and their names are that hand's (docs/hands.md).

Output: one JSON line per target {"t", "target": {joint: rad}, "coords": [...]} (with
--synergy auto also "unit": the active unit, and "unit_p": its posterior) (or the same
as JointState datagrams / an LSL outlet with --out; --out foxglove:[HOST:]PORT
publishes a recording's channels live for Foxglove instead, a read-only websocket
on 127.0.0.1 by default), then one summary line
{"summary": {"received", "accepted", "dropped": {reason: n}, "latency_ms"}}. Stream
lost / recovered is reported on stderr; bad input never stops the pipe.

The run ends after --seconds, at Ctrl-C (exit 130) or SIGTERM (exit 143), or when a
finite source ends (a recording replayed without loop); the summary is printed in
every case.
"""

SECONDS_HELP = (
    "stop after T seconds of wall-clock time (a replay included, at any speed); for an "
    "as-fast-as-possible source (synthetic:...?realtime=0), after T seconds of stream "
    "time. Default: until Ctrl-C or the end of a recording"
)


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "project",
        help="project a glove stream onto a synergy, headless (JSON lines)",
        description=DESCRIPTION,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument(
        "--source",
        default="synthetic",
        help="sliders excluded; e.g. synthetic:switch, udp:9000, lsl:NAME, serial:DEV, "
        "cyberglove-wifi:49500, recording:FILE.mcap",
    )
    p.add_argument("--db", help="synergy database file (default: built from the embedded data)")
    p.add_argument(
        "--synergy",
        default="grasp",
        help="grasp | fdms:UNIT | task:NAME | auto (default grasp). auto: the unit is "
        "chosen from the glove's motion by a Markov model over the database's units, "
        'and every line also carries "unit" and "unit_p" (its posterior)',
    )
    p.add_argument(
        "--pcs",
        type=int,
        default=None,
        help="number of principal components, 1..the synergy's PCs (default 2); with "
        "--synergy auto each unit gets min(K, its PCs) (default: the paper's PCs per unit)",
    )
    p.add_argument(
        "--out",
        default="jsonl",
        help=f"where targets go: {OUTPUT_SYNTAX}, {FOXGLOVE_SYNTAX} (every channel of a "
        "recording, live; needs pip install -e .[foxglove]). An LSL outlet advertises the "
        "source's rate; ?coords=1 adds the outlet NAME-coords (z1..zK, unit, unit_p)",
    )
    p.add_argument("--seconds", type=float, metavar="T", help=SECONDS_HELP)
    p.add_argument(
        "--calibration", help="calibration YAML (default: the glove's own or the default)"
    )
    p.add_argument("--retarget", help="retargeting map YAML (default: the standard map)")
    p.add_argument(
        "--lowpass",
        type=float,
        metavar="HZ",
        help="low-pass cutoff on the retargeted posture, Hz: above 0 and below half the "
        "stream's sample rate (default: the map's lowpass_hz, else none)",
    )
    add_hand_argument(p)
    p.set_defaults(func=run)


def load_database(path: str | None, hand: HandDescription = HAND) -> SynergyDatabase:
    if path:
        return SynergyDatabase.load(path, hand=hand)
    return SynergyDatabase.build_default(hand=hand)


def _report(text: str) -> None:
    print(f"fdms project: {text}", file=sys.stderr, flush=True)


class _Published:
    """``--out foxglove:``: each step was published with its raw sample and the switches
    before it (``process_sample``), so there is nothing left to send."""

    def __init__(self, live: FoxgloveLive) -> None:
        self.live = live

    def send(self, out: object) -> None:
        pass

    def flush(self) -> None:
        pass

    def close(self) -> None:
        self.live.stop()


def pump(
    source: QueueSource,
    pipeline: Pipeline,
    sink: TargetSink,
    seconds: float | None,
    live: FoxgloveLive | None = None,
) -> None:
    """Project samples until ``seconds`` have passed or the source has finished; with
    ``live``, every step (and every switch) also goes to it.

    ``seconds`` is wall-clock time for every source paced by the wall clock (live
    gloves, UDP, LSL, replays); a sender's timestamps never shorten or lengthen a run.
    Only an as-fast-as-possible source (``source.realtime`` false) is measured by its
    own stream clock, which it produces itself (``t = i / rate``)."""
    start = time.perf_counter()
    deadline = None if seconds is None or not source.realtime else start + seconds
    first_t: float | None = None
    seen_any = announced_lost = False
    while True:
        wait = 0.05 if deadline is None else min(0.05, max(deadline - time.perf_counter(), 0.0))
        sample = source.read(timeout=wait)
        if sample is not None:
            out = (
                pipeline.process(sample)
                if live is None
                else process_sample((live,), pipeline, sample)
            )
            if out is not None:
                sink.send(out)
            if source.peek_latest() is None:  # the end of a burst: hand the lines on now
                sink.flush()
            if deadline is None and seconds is not None:  # stream time, ends inclusive
                first_t = sample.t if first_t is None else first_t
                if sample.t - first_t >= seconds - 1e-9:
                    return
        elif source.finished or source.error is not None:
            return
        lost = source.lost
        if not lost:
            if announced_lost:
                _report("stream recovered")
            seen_any, announced_lost = True, False
        elif seen_any and not announced_lost:
            _report("stream lost, holding the last posture")
            announced_lost = True
        if deadline is not None and time.perf_counter() >= deadline:
            return


def check_pcs(synergy: Synergy, pcs: int) -> int:
    """A synergy with joints projects onto 1..max_pcs PCs (0 would output the mean)."""
    if synergy.max_pcs < 1 or not 1 <= pcs <= synergy.max_pcs:
        raise FdmsError(
            f"--pcs must be in 1..{synergy.max_pcs} for synergy {synergy.name!r} "
            f"({synergy.max_pcs} PCs), got {pcs}"
        )
    return synergy.check_pcs(pcs)


def run(args: argparse.Namespace) -> int:
    spec = parse_source_spec(args.source)
    foxglove = output_address(args.out)
    if foxglove is not None:
        import_sdk()  # not installed: one line naming the extra, exit 2
    if args.seconds is not None and not (math.isfinite(args.seconds) and args.seconds > 0):
        raise FdmsError(f"--seconds must be a positive number, got {args.seconds:g}")
    if args.lowpass is not None:
        check_cutoff(args.lowpass, what="--lowpass")
    hand = hand_description(load_hand_argument(args))
    db = load_database(args.db, hand)
    auto: AutoSwitcher | None = None
    # A bad --out is refused before anything opens.
    out_spec = parse_output(args.out) if foxglove is None else None
    if args.synergy == "auto":
        if hand is not HAND:
            raise FdmsError(
                f"--synergy auto is trained on the paper's hand's demonstrations; not "
                f"available for hand {hand.name!r}"
            )
        if args.pcs is not None and not 1 <= args.pcs <= HAND.n_joints:
            raise FdmsError(
                f"--pcs must be in 1..{HAND.n_joints} with --synergy auto, got {args.pcs}"
            )
        switcher = SynergySwitcher(db, "grasp", posture=HAND.flat_posture())
        model = db.auto_selector()
        auto = AutoSwitcher(switcher, model, args.pcs)
        coords = max(auto.pcs_for(unit) for unit in model.units)  # the most any unit has
    else:
        synergy = db.get(args.synergy)
        pcs = coords = check_pcs(synergy, 2 if args.pcs is None else args.pcs)
        switcher = SynergySwitcher(db, synergy.name, pcs=pcs, posture=hand.flat_posture())
    calibration = Calibration.load(args.calibration) if args.calibration else None
    retarget = RetargetMap.load(args.retarget) if args.retarget else None
    print_warning(source_exposure_warning(spec))
    print_warning(output_exposure_warning(args.out))
    live: FoxgloveLive | None = None
    if foxglove is not None:
        print_warning(foxglove_exposure_warning(*foxglove))
        live = FoxgloveLive(*foxglove)
        live.start()  # a busy port: exit 1
    source = open_source(spec)
    try:
        # The cutoff against the stream's rate (Nyquist), known once the source is open;
        # so is the rate an LSL outlet advertises.
        pipeline = Pipeline.for_source(
            source, switcher, calibration, retarget, lowpass_hz=args.lowpass
        )
        sink: TargetSink = (
            _Published(live)
            if live is not None or out_spec is None
            else open_sink(
                out_spec, output_rate_hz(source), coords_channels=coords, joints=hand.joints
            )
        )
    except BaseException:
        source.close()
        raise
    pipeline.auto = auto
    if source.listen_address:
        _report(f"listening on {source.listen_address}")
    if live is not None:
        _report(f"foxglove live view on {live.url}")
    interrupted = False
    try:
        pump(source, pipeline, sink, args.seconds, live)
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
    if source.error is not None:  # after the summary: what came before it is kept
        raise SourceStoppedError.of(source)
    return 130 if interrupted else 0
