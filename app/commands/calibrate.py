"""``fdms calibrate``: calibrate a CyberGlove (or a camera) from a flat hand and a fist.

Asks the wearer to hold each pose ("hold FLAT hand, press Enter"; with --no-prompt the
poses are captured one after the other, SECONDS each), averages the valid raw readings
of each pose after a short settling time, and writes the per-sensor gain/offset YAML
that ``fdms project --calibration`` and the dashboard read. Sensors the two poses do
not move (abduction, palm arch, wrist) keep the base gain (--base, default the
standard one) and are zeroed at the flat hand.

With --thumb-poses FILE.yaml (or "default", the bundled set), 5-8 thumb poses follow
and the thumb rows of the retargeting map are refitted by least squares; that map is
written to --retarget-out (default CALIB.retarget.yaml) for ``fdms project --retarget``.

A camera (``--source camera:N`` or ``video:PATH``): each pose's keypoints are averaged
and the hand fitted to them; the file maps those fits onto the flat hand and the fist,
per joint, for ``--source camera:N?calibration=CALIB.yaml``.

Progress and prompts go to stderr, the summary to stdout. Bad input (unknown source,
a pose without valid samples, a sensor that did not move, an unwritable output) is
one line and exit 2, and nothing is written.
"""

from __future__ import annotations

import argparse
import math
import sys
from dataclasses import replace
from pathlib import Path
from typing import Protocol

from app.streams.calibrate_session import (
    DEFAULT_SECONDS,
    DEFAULT_SETTLE_S,
    DEFAULT_TIMEOUT_S,
    THUMB_POSES_FILE,
    TWO_POSES,
    CalibrationResult,
    Pose,
    PoseAnnouncer,
    PoseCapture,
    calibrate,
    capture_pose,
    load_thumb_poses,
    pose_list,
)
from app.streams.calibration import Calibration
from app.streams.registry import open_source
from app.streams.retarget import THUMB_JOINTS, RetargetMap
from app.streams.spec import KIND_OPTIONS, SourceSpec, parse_source_spec
from synergies.atomicfile import check_targets
from synergies.atomicfile import write_files as atomic_write
from synergies.errors import FdmsError, FdmsRuntimeError
from synergies.hand import HAND

DESCRIPTION = """\
Calibrate a CyberGlove from a flat hand and a fist.

Asks the wearer to hold each pose ("hold FLAT hand, press Enter"; with --no-prompt the
poses are captured one after the other, SECONDS each), averages the valid raw readings
of each pose after a short settling time, and writes the per-sensor gain/offset YAML
that "fdms project --calibration" and the dashboard read. Sensors the two poses do
not move (abduction, palm arch, wrist) keep the base gain (--base, default the
standard one) and are zeroed at the flat hand.

With --thumb-poses FILE.yaml (or "default", the bundled set), 5-8 thumb poses follow
and the thumb rows of the retargeting map are refitted by least squares; that map is
written to --retarget-out (default CALIB.retarget.yaml) for "fdms project --retarget".

Progress and prompts go to stderr, the summary to stdout. Bad input (unknown source,
a pose without valid samples, a sensor that did not move, an unwritable output) is
one line and exit 2, and nothing is written; outputs are checked before any pose.
"""


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "calibrate",
        help="calibrate a CyberGlove from a flat hand and a fist (writes calibration YAML)",
        description=DESCRIPTION,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument(
        "--source",
        required=True,
        help="the glove: serial:DEV, cyberglove-wifi:[HOST:]PORT, udp:PORT, lsl:NAME, "
        "synthetic; or a camera: camera:N, video:PATH",
    )
    p.add_argument(
        "--sensors",
        type=int,
        metavar="22|18",
        help="glove layout (default: what the glove sends)",
    )
    p.add_argument(
        "--seconds",
        type=float,
        default=DEFAULT_SECONDS,
        help=f"seconds averaged per pose (default {DEFAULT_SECONDS:g})",
    )
    p.add_argument(
        "--settle",
        type=float,
        default=DEFAULT_SETTLE_S,
        help=f"seconds skipped at the start of each pose (default {DEFAULT_SETTLE_S:g})",
    )
    p.add_argument(
        "--timeout",
        type=float,
        default=DEFAULT_TIMEOUT_S,
        help=f"seconds to wait for a pose's first sample (default {DEFAULT_TIMEOUT_S:g})",
    )
    p.add_argument(
        "--poses",
        default=",".join(TWO_POSES),
        help="order of the two calibration poses (default flat,fist)",
    )
    p.add_argument(
        "--thumb-poses",
        metavar="FILE.yaml",
        help='5-8 thumb poses for the thumb fit ("default": the bundled set)',
    )
    p.add_argument(
        "--base", metavar="CALIB.yaml", help="calibration whose gains unmoved sensors keep"
    )
    p.add_argument(
        "--retarget",
        metavar="MAP.yaml",
        help="retargeting map the thumb fit refines (default: standard)",
    )
    p.add_argument("--retarget-out", metavar="MAP.yaml", help="where the thumb-fitted map goes")
    p.add_argument(
        "--no-prompt",
        action="store_true",
        help="do not wait for Enter: capture the poses one after the other",
    )
    p.add_argument("-o", "--output", required=True, metavar="CALIB.yaml", help="calibration file")
    p.set_defaults(func=run)


def _err(text: str) -> None:
    print(f"fdms calibrate: {text}", file=sys.stderr, flush=True)


class _Saved(Protocol):
    def save(self, path: str | Path) -> Path: ...


def write_files(files: list[tuple[Path, _Saved]]) -> None:
    """Write every file or none (:func:`synergies.atomicfile.write_files`); an error
    is one line naming the user's path: exit 2 for a path that cannot be a file, as the
    check before the capture says, exit 1 for the world failing (a full disk)."""
    atomic_write(
        [(path, obj.save) for path, obj in files], refused=FdmsError, failed=FdmsRuntimeError
    )


def with_sensors(spec: SourceSpec, n_sensors: int | None) -> SourceSpec:
    """Tell a source that takes a ``sensors`` option (the synthetic glove) the layout."""
    if n_sensors is None or spec.kind != "synthetic" or "sensors" in spec.options:
        return spec
    assert "sensors" in KIND_OPTIONS[spec.kind]
    return replace(spec, options={**spec.options, "sensors": str(n_sensors)})


def _positive(value: float, flag: str, allow_zero: bool = False) -> float:
    ok = math.isfinite(value) and (value >= 0 if allow_zero else value > 0)
    if not ok:
        raise FdmsError(f"{flag} must be {'>= 0' if allow_zero else 'positive'}, got {value:g}")
    return value


def _announcer(prompt: bool, seconds: float, settle: float) -> PoseAnnouncer:
    def announce(pose: Pose, index: int, count: int) -> None:
        step = f"[{index + 1}/{count}]"
        if not prompt:
            _err(f"{step} hold {pose.describe()}: capturing {settle + seconds:g} s")
            return
        print(f"{step} hold {pose.describe()}, press Enter", file=sys.stderr, flush=True)
        if not sys.stdin.readline():
            raise FdmsError(
                f"stdin closed before the {pose.label} pose; use --no-prompt for scripted runs"
            )
        _err(f"{step} capturing {pose.label} for {settle + seconds:g} s, hold still")

    return announce


def _drops(dropped: dict[str, int]) -> str:
    return ", ".join(f"{r} {n}" for r, n in dropped.items()) or "none"


def _on_capture(cap: PoseCapture) -> None:
    _err(f"  {cap.pose.label}: {cap.used} samples used, dropped: {_drops(cap.dropped)}")
    if cap.unsteady:
        _err(f"  warning: the hand moved during {cap.pose.label} ({', '.join(cap.unsteady)})")


def summary_text(
    result: CalibrationResult, source: str, output: Path, retarget_out: Path | None
) -> str:
    cal = result.calibration
    captures = {c.pose.name: c for c in result.captures[:2]}
    flat, fist = captures["flat"], captures["fist"]
    lines = [f"calibration of {source} ({len(cal.sensors)} sensors)", ""]
    lines.append(f"{'pose':<28}{'used':>6}  dropped")
    for cap in result.captures:
        lines.append(f"{cap.pose.label:<28}{cap.used:>6}  {_drops(cap.dropped)}")
    lines += ["", f"{'sensor':<16}{'gain':>9}{'offset':>9}{'flat':>8}{'fist':>8}"]
    for i, s in enumerate(cal.sensors):
        mark = "" if result.moved[i] else "  (base gain: not moved by flat/fist)"
        lines.append(
            f"{s:<16}{cal.gain[i]:>9.4f}{cal.offset[i]:>9.4f}"
            f"{flat.mean[i]:>8.4f}{fist.mean[i]:>8.4f}{mark}"
        )
    lines += ["", f"wrote {output}"]
    if result.retarget is not None and result.thumb_rms is not None:
        rms = ", ".join(f"{j} {math.degrees(result.thumb_rms[j]):.2f} deg" for j in THUMB_JOINTS)
        lines.append(f"thumb fit over {len(result.captures) - 2} poses: rms {rms}")
        lines.append(f"wrote {retarget_out} (use with fdms project --retarget)")
    return "\n".join(lines) + "\n"


def _calibrate_camera(
    spec: SourceSpec,
    poses: tuple[Pose, ...],
    seconds: float,
    settle: float,
    timeout: float,
    output: Path,
    no_prompt: bool,
) -> int:
    """The camera's two poses: average each pose's keypoints, fit the hand to them, and
    write the per-joint gain and offset that map the fits onto the flat hand and the
    fist (``camera:N?calibration=FILE`` reads it)."""
    from app.streams.keypoint_image import ImageRetargeter
    from app.streams.keypoint_stage import KeypointSettings, two_pose_keypoint_calibration

    source = open_source(spec)
    announce = _announcer(not no_prompt, seconds, settle)
    fits = {}
    try:
        settings = source.keypoint_settings  # type: ignore[attr-defined]
        for i, pose in enumerate(poses):
            announce(pose, i, len(poses))
            cap = capture_pose(
                source, pose, seconds=seconds, settle=settle, timeout=timeout, kind="keypoints"
            )
            _err(f"{pose.label}: {cap.used} frames")
            fits[pose.name] = ImageRetargeter(settings.hand, settings.fit)(cap.mean)
    finally:
        source.close()
    calibration = two_pose_keypoint_calibration(fits["flat"], fits["fist"])
    written = KeypointSettings(hand=settings.hand, calibration=calibration, fit=settings.fit)
    write_files([(output, written)])
    sys.stdout.write(
        f"camera calibration of {spec} written to {output}\n"
        + "".join(
            f"  {j:11s} gain {g:5.2f}  offset {o:+.2f}\n"
            for j, g, o in zip(HAND.joints, calibration.gain, calibration.offset, strict=True)
        )
    )
    return 0


def run(args: argparse.Namespace) -> int:
    if args.sensors is not None and args.sensors not in (18, 22):
        raise FdmsError(f"--sensors must be 22 or 18, got {args.sensors}")
    seconds = _positive(args.seconds, "--seconds")
    settle = _positive(args.settle, "--settle", allow_zero=True)
    timeout = _positive(args.timeout, "--timeout")
    poses = pose_list(args.poses.split(","))
    thumb_poses: tuple[Pose, ...] = ()
    if args.thumb_poses:
        thumb_file = THUMB_POSES_FILE if args.thumb_poses == "default" else args.thumb_poses
        thumb_poses = load_thumb_poses(thumb_file)
    elif args.retarget or args.retarget_out:
        raise FdmsError("--retarget and --retarget-out apply with --thumb-poses only")
    base = Calibration.load(args.base) if args.base else None
    retarget = RetargetMap.load(args.retarget) if args.retarget else None
    output = Path(args.output)
    retarget_out: Path | None = None
    if thumb_poses:
        retarget_out = (
            Path(args.retarget_out)
            if args.retarget_out
            else output.with_name(f"{output.stem}.retarget.yaml")
        )
        if retarget_out.resolve() == output.resolve():
            raise FdmsError("--retarget-out must differ from the calibration output")
    check_targets([path for path in (output, retarget_out) if path is not None])
    spec = parse_source_spec(args.source)
    if not spec.is_stream:
        raise FdmsError("'sliders' is not a glove; calibrate needs a glove stream")
    if spec.kind in ("camera", "video"):
        if thumb_poses or base is not None or args.sensors is not None:
            raise FdmsError("--thumb-poses, --base and --sensors are for gloves, not a camera")
        return _calibrate_camera(spec, poses, seconds, settle, timeout, output, args.no_prompt)
    n_sensors = args.sensors
    if n_sensors is None and base is not None:
        n_sensors = len(base.sensors)
    source = open_source(with_sensors(spec, n_sensors))
    if source.listen_address:
        _err(f"listening on {source.listen_address}")
    try:
        result = calibrate(
            source,
            poses=poses,
            thumb_poses=thumb_poses,
            seconds=seconds,
            settle=settle,
            timeout=timeout,
            n_sensors=n_sensors,
            base=base,
            retarget=retarget,
            announce=_announcer(not args.no_prompt, seconds, settle),
            on_capture=_on_capture,
        )
    finally:
        source.close()
    files: list[tuple[Path, _Saved]] = [(output, result.calibration)]
    if result.retarget is not None and retarget_out is not None:
        files.append((retarget_out, result.retarget))
    write_files(files)
    sys.stdout.write(summary_text(result, str(spec), output, retarget_out))
    sys.stdout.flush()
    return 0
