"""``fdms sim``: run a scene headless, optionally replaying an embedded demonstration.

``fdms scenes`` (``app/commands/scenes.py``) lists the scenes and the demonstrations.
"""

from __future__ import annotations

import argparse
import json
import time

from app.commands import sim_analysis
from app.commands.common import add_hand_argument, load_hand_argument
from app.sim.arm_path import arm_joint_path
from app.sim.model import SCENES
from app.sim.posture_sequence import (
    ServoRelease,
    grasp_end_index,
    manipulation_end_index,
    replay_demo,
)
from app.sim.simulation import Simulation
from app.sim.tasks import TaskStatus
from synergies.datasets.controls import broken_demo, loosened_demo
from synergies.datasets.demos import Demo, load_demo
from synergies.errors import FdmsError, UnknownNameError
from synergies.hand import HAND

DEFAULT_HOLD_SECONDS = 2.0
MAX_SECONDS = 3600.0  # an hour of physics; also keeps inf / 1e308 out of the step count


def register(subparsers: argparse._SubParsersAction) -> None:
    sim = subparsers.add_parser(
        "sim",
        help="run a scene headless, optionally replaying a demonstration",
        description="Run a MuJoCo scene headless from its start keyframe, replaying one of "
        "the embedded demonstrations (or holding the start pose), and report the task "
        "detector's verdict, simulated and wall time.",
    )
    sim.add_argument("--scene", required=True, help=f"one of: {', '.join(SCENES)}")
    sim.add_argument("--demo", help="embedded demonstration to replay (see `fdms scenes`)")
    sim.add_argument(
        "--broken",
        action="store_true",
        help="replay the demo with its manipulating digits held still",
    )
    sim.add_argument(
        "--perturb",
        metavar="KIND",
        help="loosen: open every holding (F) finger by 0.3 rad from the manipulate phase on; "
        "release[@PHASE][:FINGERS]: the named hand servos lose their force from PHASE "
        "(default all fingers from the lift; :holding = the task's fixed fingers from the "
        "manipulation; or e.g. :index,middle). The negative controls of the hold: the "
        "object must slip or drop",
    )
    sim.add_argument(
        "--seconds",
        type=float,
        help="simulated seconds (default: the demo's length + settle, or 2 s)",
    )
    sim.add_argument("--realtime", action="store_true", help="pace the physics to the wall clock")
    sim.add_argument("--format", choices=("text", "json"), default="text", help="output format")
    sim.add_argument("--trial-seed", metavar="SEED:INDEX",
                     help="replay as trial INDEX of the randomized sweep seeded SEED")  # fmt: skip
    sim.add_argument("--line", help="with --trial-seed: approximate by this synergy line first")
    sim.add_argument("--pcs", type=int, metavar="K", help="with --line: its number of PCs")
    add_hand_argument(sim)
    sim_analysis.add_arguments(sim)
    sim.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    if args.scene not in SCENES:
        raise UnknownNameError("scene", args.scene, SCENES)
    if args.seconds is not None and not 0 < args.seconds <= MAX_SECONDS:
        raise FdmsError(
            f"--seconds {args.seconds}: must be in (0, {MAX_SECONDS:g}] simulated seconds"
        )
    if args.broken and not args.demo:
        raise FdmsError("--broken needs --demo")
    hand = load_hand_argument(args)
    if hand is not None and not hand.is_paper:
        from hand_assets.handfile import check_scene_for_hand

        check_scene_for_hand(args.scene, hand)
        if args.demo or args.trial_seed is not None or args.line is not None or args.perturb:
            raise FdmsError(
                "--demo, --perturb and --trial-seed replay the paper's hand's task "
                f"demonstrations; hand {hand.name!r} runs the bare scene only"
            )
    if args.trial_seed is not None or args.line is not None or args.pcs is not None:
        if sim_analysis.wanted(args):
            raise FdmsError("--analysis replays a demo as it is; drop --trial-seed/--line/--pcs")
        from app.commands.sim_trial import run as run_trial

        return run_trial(args)
    if args.perturb is not None:
        from app.sim.perturb import check_kind  # here: only --perturb needs it

        check_kind(args.perturb)
    if args.perturb and not args.demo:
        raise FdmsError("--perturb needs --demo")
    if args.perturb and args.broken:
        raise FdmsError("--perturb and --broken are separate controls; give one")
    demo = None
    if args.demo:
        if args.broken:
            demo = broken_demo(args.demo)
        elif args.perturb == "loosen":
            demo = loosened_demo(args.demo)
        else:
            demo = load_demo(args.demo)
        if demo.task != args.scene:
            raise FdmsError(
                f"demo {args.demo!r} is a {demo.task} demonstration; use --scene {demo.task}"
            )
    release = None
    if demo is not None and args.perturb and args.perturb.startswith("release"):
        from app.sim.perturb import parse_release

        # --perturb is refused above for any hand but the paper's (its demonstrations).
        spec = parse_release(args.perturb, demo, HAND)
        release = ServoRelease(spec.start, spec.joints)
        if args.realtime:
            raise FdmsError("--perturb release is for a headless replay; drop --realtime")
    # Every option is checked before the scene loads, and the CSV's path with them; the
    # file is written when the run is over (sim_analysis.finish).
    csv_path = sim_analysis.csv_path(args)
    grip = series = released_at = None
    with Simulation(args.scene, hand) as sim:
        if sim_analysis.wanted(args):
            series = sim_analysis.attach(sim, with_volume=bool(args.analysis_csv))
        wall0, cpu0 = time.perf_counter(), time.process_time()
        if args.realtime:
            result = _run_realtime(sim, demo, args.seconds)
        elif demo is not None:
            replay = replay_demo(sim, demo, seconds=args.seconds, release=release)
            result, grip, released_at = replay.status, replay.grip, replay.released_at
        else:
            sim.run_for(args.seconds or DEFAULT_HOLD_SECONDS)
            result = sim.task
        wall, cpu = time.perf_counter() - wall0, time.process_time() - cpu0
        sim_seconds = float(sim.data.time)
        warnings = sim.warnings()
    report = {
        "scene": args.scene,
        **({"hand": hand.name} if hand is not None and not hand.is_paper else {}),
        "demo": demo.name if demo else None,
        "sim_seconds": round(sim_seconds, 4),
        "wall_seconds": round(wall, 4),
        "cpu_seconds": round(cpu, 4),  # of the replay, as wall_seconds (the process's CPU)
        "realtime_factor": round(sim_seconds / wall, 2) if wall > 0 else None,
        "success": bool(result.success),
        "cause": result.cause,
        "object_drift_mm": result.detail.get("object_drift_mm"),
        "object_drift_deg": result.detail.get("object_drift_deg"),
        "held_after_s": result.detail.get("held_after_s"),
        # Total hand–object normal force at mid-hold (mj_contactForce), and its ratio to
        # the object's weight; null when the run ends before the hold.
        "grip_normal_N": None if grip is None else round(grip.normal_n, 3),
        "grip_to_weight": None if grip is None else round(grip.to_weight, 2),
        # The share of the weight the contact normals carry (an object resting on a
        # phalanx or hanging on a lug); a grip carries it by friction.
        "grip_normals_share": None if grip is None else round(grip.normals_share, 3),
        # ... and the share its friction carries: a grip's ~1; far less once the object
        # has fallen out of the hand or hangs on the fingers (--perturb release).
        "grip_friction_share": None if grip is None else round(grip.friction_share, 3),
        "perturb": args.perturb,
        "task": {"name": result.name, "text": result.text, **result.detail},
        "warnings": warnings,
    }
    if series is not None:
        from app.sim.grasp_series import demo_phases  # with --analysis only

        report["analysis"] = sim_analysis.finish(series, demo_phases(demo), csv_path, released_at)
    if args.format == "json":
        print(json.dumps(report, ensure_ascii=False))
    else:
        print(f"scene {report['scene']}  demo {report['demo'] or '-'}")
        if result.name == "none":  # the bare scene: nothing to succeed at, nothing failed
            print("no task in this scene (hand and arm only)")
        else:
            print(f"{result.text}  success={report['success']}  cause={report['cause']}")
        if grip is not None:
            print(f"grip at mid-hold {grip.normal_n:.1f} N = {grip.to_weight:.1f}x the weight")
        print(
            f"simulated {report['sim_seconds']:.2f} s in {report['wall_seconds']:.2f} s "
            f"({report['realtime_factor']}x real time)"
        )
        if warnings:
            print(f"MuJoCo warnings: {warnings}")
        if series is not None:
            sim_analysis.print_text(report["analysis"])
    return 0


def _run_realtime(sim: Simulation, demo: Demo | None, seconds: float | None) -> TaskStatus:
    """Paced run on the physics thread; demo samples are fed on the wall clock."""
    duration = seconds or (demo.duration + 0.3 if demo is not None else DEFAULT_HOLD_SECONDS)
    arm = None
    if demo is not None and demo.palm_offset is not None:
        arm = arm_joint_path(sim.scene, demo.palm_offset)
    grasp_end = grasp_end_index(demo.phases) if demo is not None else None
    manipulation_end = manipulation_end_index(demo) if demo is not None else None
    sim.start(realtime=True)
    try:
        t0 = time.perf_counter()
        i = 0
        while (elapsed := time.perf_counter() - t0) < duration:
            if demo is not None:
                while i + 1 < len(demo.t) and demo.t[i + 1] <= elapsed:
                    i += 1
                    if i == grasp_end:
                        sim.mark_grasped()
                    if i == manipulation_end:
                        sim.mark_manipulated()
                sim.set_hand_target(demo.postures[i])
                if arm is not None:
                    sim.set_arm_target(arm[i])
            time.sleep(0.005)
    finally:
        sim.stop()
    return sim.task
