"""``fdms record --source SRC [--seconds T] [-o FILE.mcap]``: record a session headless.

The same recorder the dashboard's Record button uses: the glove stream through the
projection pipeline, every step and every synergy switch, into a crash-safe MCAP file
(flushed every 50 ms; a killed process loses at most 100 ms). Without ``-o`` the file
is ``recordings/<UTC timestamp>-<name>.mcap``. An existing ``-o`` file is replaced only
with ``--overwrite``, and never when it is the recording being replayed. Ctrl-C or
SIGTERM stops and finishes the file; a full disk stops with a one-line error and keeps
what was written.
"""

from __future__ import annotations

import argparse
import math
import os
import signal
import time
from pathlib import Path
from types import FrameType
from typing import TYPE_CHECKING, Any

import yaml

from app.commands.common import add_hand_argument, load_database, load_hand_argument
from app.commands.project import check_pcs
from app.mcapfile.errors import RecordingError
from app.mcapfile.metadata import SessionInfo
from app.recording.recorder import DEFAULT_DIRECTORY, Recorder
from app.sim.model import SCENES, scene_path
from app.streams.base import SourceStoppedError
from app.streams.calibration import Calibration
from app.streams.exposure import print_warning, source_exposure_warning
from app.streams.pipeline import Pipeline
from app.streams.registry import open_source
from app.streams.retarget import RetargetMap
from app.streams.spec import SourceSpec, parse_source_spec
from synergies.errors import FdmsError
from synergies.hand import HAND
from synergies.switching import SynergySwitcher

if TYPE_CHECKING:
    from hand_assets.handfile import LoadedHand

POLL_S = 0.01  # the live loop's period: the dashboard runs its pipeline at 100 Hz too
GRASP_HZ = 30.0  # /grasp/quality: the dashboard's rate, ~2 ms each on the physics thread
FLANGE_BODY = "tool_flange"  # the UR3e body the hand is mounted on
OUTPUT_SUFFIX = ".mcap"

DESCRIPTION = (
    "Record a glove session headless into a crash-safe MCAP file, with the same "
    "recorder the dashboard's Record button uses: the glove stream through the "
    "projection pipeline, every step and every synergy switch, flushed every 50 ms (a "
    "killed process loses at most 100 ms). Without -o the file is "
    "recordings/<UTC timestamp>-<name>.mcap. An existing -o file is replaced only with "
    "--overwrite, and never when it is the recording being replayed (--source "
    "recording:FILE). Ctrl-C or SIGTERM stops and finishes the file; a full disk stops "
    "with a one-line error and keeps what was written."
)


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "record",
        help="record a glove session to a crash-safe MCAP file, headless",
        description=DESCRIPTION,
    )
    p.add_argument("--source", required=True, help="e.g. synthetic:switch, udp:9000, lsl:NAME")
    p.add_argument("--seconds", type=float, help="stop after T seconds (default: until Ctrl-C)")
    p.add_argument(
        "-o", "--output", metavar="FILE.mcap", help="default recordings/<UTC>-<name>.mcap"
    )
    p.add_argument(
        "--overwrite",
        action="store_true",
        help="replace an existing -o file (never the recording being replayed)",
    )
    p.add_argument("--name", help="session name in the default file name (default: the source)")
    p.add_argument("--db", help="synergy database file (default: built from the embedded data)")
    p.add_argument("--synergy", default="grasp", help="grasp | fdms:UNIT | task:NAME")
    p.add_argument("--pcs", type=int, default=2, help="number of principal components")
    p.add_argument("--calibration", help="calibration YAML (default: the glove's own)")
    p.add_argument("--retarget", help="retargeting map YAML (default: the standard map)")
    p.add_argument(
        "--scene",
        help="also run this MuJoCo scene in real time, driven by the targets, and record "
        f"its joint state, the arm pose and task success (one of: {', '.join(SCENES)}); "
        "another hand than the paper's (--hand) has bare only",
    )
    add_hand_argument(p)
    p.set_defaults(func=run)


def _same_file(a: Path, b: Path) -> bool:
    """The same file, through symlinks, ``..`` and hard links alike."""
    if a.resolve() == b.resolve():
        return True
    try:
        return os.path.samefile(a, b)
    except OSError:  # one of them does not exist
        return False


def check_output(output: str | None, spec: SourceSpec, overwrite: bool) -> Path | None:
    """The ``-o`` file, refused (one line, nothing written) when it is not ``.mcap``, is
    the recording being replayed, or exists and ``overwrite`` is not given."""
    if output is None:
        return None
    path = Path(output)
    if path.suffix.lower() != OUTPUT_SUFFIX:
        raise FdmsError(f"output must be an {OUTPUT_SUFFIX} file, got {output}")
    if spec.kind == "recording" and _same_file(path, Path(spec.target)):
        raise FdmsError(f"output {output} is the recording being replayed; choose another -o")
    if path.is_dir():
        raise FdmsError(f"output {output} is a directory")
    if not overwrite and (path.exists() or path.is_symlink()):
        raise FdmsError(f"output {output} already exists; pass --overwrite to replace it")
    return path


class _Stop:
    """SIGTERM ends the recording like Ctrl-C: the file gets its summary and footer."""

    def __init__(self) -> None:
        self.requested = False

    def __call__(self, signum: int, frame: FrameType | None) -> None:
        self.requested = True


def _yaml(document: dict) -> str:
    return yaml.safe_dump(document, sort_keys=False)


def run(args: argparse.Namespace) -> int:
    spec = parse_source_spec(args.source)
    print_warning(source_exposure_warning(spec))
    if args.seconds is not None and not (math.isfinite(args.seconds) and args.seconds > 0):
        # inf too: with no --seconds it records until stopped, as `fdms project` says
        raise FdmsError(f"--seconds must be a positive number, got {args.seconds:g}")
    output = check_output(args.output, spec, args.overwrite)
    if args.scene is not None:
        scene_path(args.scene)  # an unknown scene: one line before anything starts
    loaded = load_hand_argument(args)
    hand = HAND if loaded is None else loaded.description
    if loaded is not None and args.scene is not None:
        from hand_assets.handfile import check_scene_for_hand

        check_scene_for_hand(args.scene, loaded)
    db = load_database(args.db, hand)
    synergy = db.get(args.synergy)
    switcher = SynergySwitcher(db, synergy.name, check_pcs(synergy, args.pcs), hand.flat_posture())
    calibration = Calibration.load(args.calibration) if args.calibration else None
    retarget = RetargetMap.load(args.retarget) if args.retarget else None
    name = args.name or spec.kind + (f"-{spec.target}" if spec.kind == "synthetic" else "")
    sim = _open_sim(args.scene, loaded)
    try:
        source = open_source(spec)
    except BaseException:
        if sim is not None:
            sim.stop()
        raise
    try:
        pipeline = Pipeline.for_source(source, switcher, calibration, retarget)
        calibration = calibration or source.calibration
        session = SessionInfo(
            name=name,
            source=str(spec),
            synergy=synergy.name,
            pcs=switcher.pcs,
            calibration_yaml=_yaml(calibration.to_dict()) if calibration is not None else None,
            retarget_yaml=_yaml(retarget.to_dict()) if retarget is not None else None,
            database=db,
            database_path=args.db,
            # Another hand's scene is named with the hand: the /scene and /tf drawing
            # (app/recording/feed.py) knows the paper's scenes only and skips it.
            scene=(args.scene or "")
            if hand is HAND or not args.scene
            else f"{args.scene}:{hand.name}",
            # Another hand: its name and joints (the topics carry the joint names too).
            extra={"hand": hand.name, "hand_joints": ",".join(hand.joints)}
            if hand is not HAND
            else {},
        )
        recorder = Recorder()
        path = recorder.start(
            output, session, directory=DEFAULT_DIRECTORY, overwrite=args.overwrite
        )
        _record_grasp(sim, recorder)
        try:
            recorder.record_event("source_change", text=str(spec), source=str(spec))
            _pump(recorder, pipeline, source, args.seconds, sim)
        except BaseException:
            # Ctrl-C / SIGTERM (app/cli.py raises KeyboardInterrupt) outside the pump, or
            # an error: the file still gets its summary and index.
            recorder.stop()
            raise
    finally:
        source.close()
        if sim is not None:
            sim.stop()
    status = recorder.stop()
    if status.error:
        raise RecordingError(f"{status.error}; {path} holds what was written before")
    print(f"{path}  {status.messages} messages  {status.bytes} bytes  {status.elapsed_s:.1f} s")
    if source.error is not None:
        raise SourceStoppedError(f"{SourceStoppedError.of(source)}; {path} holds what came before")
    return 0


def _open_sim(scene: str | None, hand: LoadedHand | None = None) -> Any:
    if scene is None:
        return None
    from app.sim.simulation import Simulation

    sim = Simulation(scene, hand)
    sim.start(realtime=True)
    return sim


def _record_grasp(sim: Any, recorder: Recorder) -> None:
    """The held object's grasp quality on ``/grasp/quality`` (a scene without one: none)."""
    if sim is None:
        return
    from app.sim.grasp import GraspObserver, analyzer_for

    analyzer = analyzer_for(sim)
    if analyzer is not None:
        sim.observers.append(GraspObserver(analyzer, recorder.record_grasp, GRASP_HZ))


def _pump(
    recorder: Recorder, pipeline: Pipeline, source: object, seconds: float | None, sim: Any
) -> None:
    stop = _Stop()
    previous = signal.signal(signal.SIGTERM, stop)
    start = time.perf_counter()
    # A hand on a fixed mount has no flange: no end-effector pose then.
    flange = (
        sim.body_names.index(FLANGE_BODY)
        if sim is not None and FLANGE_BODY in sim.body_names
        else None
    )
    try:
        while not stop.requested and recorder.recording:
            outputs = recorder.process(pipeline, source)  # type: ignore[arg-type]
            if sim is not None:
                if outputs:
                    sim.set_hand_target(outputs[-1].target)
                recorder.record_sim(sim.poses(), ee_body=flange)
            if seconds is not None and time.perf_counter() - start >= seconds:
                break
            if source.finished:  # a finite source (a replay without loop) has ended
                break
            if source.error is not None:  # its reader stopped: nothing more will come
                break
            time.sleep(POLL_S)
    except KeyboardInterrupt:
        pass
    finally:
        signal.signal(signal.SIGTERM, previous)
