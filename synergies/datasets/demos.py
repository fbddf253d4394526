"""Embedded task demonstrations: 100 Hz trajectories of the ten hand joints.

They stand in for the paper's teleoperated demonstrations (ten per task, for the
task-specific synergies, plus held-out ones for evaluation). Each is generated from
a keyframe-to-keyframe script with seeded human-like variability: phase durations
(±15%), amplitudes (a few hundredths of a radian per joint), a smooth tremor of about
5 mrad, and rounded (minimum-jerk) transitions. The same name always gives the same
trajectory.

Every demonstration starts at its scene's start keyframe (``hand_assets/scenes.py``;
a test checks they agree), so a simulation replays it from that keyframe. Each is a
whole task: beside the hand postures it carries the palm's path (``palm_offset``,
world frame, from the start keyframe's palm), which the simulation follows by IK.

- switch: reach the handle (7 cm), grasp it with all fingers (the thumb waits off the
  head), lift it 8 cm off its pedestal, press the head button with the thumb while the
  others hold, hold. Phases ``reach``, ``grasp``, ``lift``, ``press``, ``hold``.
- scissors: reach (the open hand shapes for the forks and comes down 7 cm onto the
  scissors on their stand), grasp (ring and little fingers close on the handle bar),
  lift 8 cm, open and close three times (index/middle MCP extend to 0.15-0.25 rad and
  flex 0.15 rad past the grasp), hold. Phases ``reach``, ``grasp``, ``lift``,
  ``cycle1``..``cycle3``, ``hold``.
- spray: reach, the middle, ring and little fingers close on the neck and the index
  curls in front of the trigger (off it), lift, pull (the index curls tighter onto the
  trigger and back), hold. Phases ``reach``, ``grasp``, ``lift``, ``pull``, ``hold``.
- pen: reach, the fingers close round the barrel (the little finger squeezes it), lift,
  the thumb prepares (turns a little further into opposition) and clicks the knock on
  its post (flexing and turning further), hold. Phases
  ``reach``, ``grasp``, ``lift``, ``click`` (prepare and click), ``hold``.

The negative controls (the broken, loosened and grasp-only variants of a
demonstration) are in :mod:`synergies.datasets.controls`.
"""

from __future__ import annotations

import zlib
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from synergies.errors import UnknownNameError
from synergies.hand import HAND

RATE_HZ = 100.0
TRAIN_COUNT = 10
EVAL_COUNT = 10
TASKS: tuple[str, ...] = ("switch", "scissors", "spray", "pen")

# Start keyframes of the scenes (hand_assets/scenes.py), in HAND order.
SWITCH_START = np.array([0.5, 0.0, 0.1, 0.1, 0.1, 0.1, 0.1, 0.1, 0.1, 0.1])
SCISSORS_START = np.array([0.3, 0.0, 0.1, 0.1, 0.1, 0.1, 0.1, 0.1, 0.1, 0.1])  # open hand
SPRAY_START = np.array([0.05, 0.0, 0.1, 0.1, 0.1, 0.1, 0.1, 0.1, 0.1, 0.1])
SPRAY_INDEX_REST = np.array([0.5, 1.0])  # index MCP, PIP curled ~17 mm off the trigger
PEN_START = np.array([0.4, 0.0, 0.1, 0.1, 0.1, 0.1, 0.1, 0.1, 0.1, 0.1])

# Arm path of the pick-up tasks (world frame, from the start keyframe's palm): the
# reach brings the open hand 7 cm palmar onto the object, the lift raises it 8 cm.
SWITCH_REACH = (0.0, 0.07, 0.0)
LIFT_HEIGHT = 0.08
# Switch grasp: the thumb waits off the head (rot, mcp) while the fingers close a
# little past where the handle stops them (a squeeze under 0.3 rad, so a 0.3 rad
# loosening lets go); the press flexes the thumb MCP.
SWITCH_GRASP = np.array([0.5, 0.1, 1.3, 1.2, 1.3, 1.2, 1.3, 1.2, 1.1, 1.0])
SWITCH_PRESS_MCP = (0.75, 0.9)

# Scissors (hand_assets/scissors.py): the open hand comes down 7 cm onto them, shaped as
# the forks take thumb, index and middle (hand_assets/scenes.py SCISSORS_IN_FORKS); the
# ring and little fingers curl along (the handle bar rises proximal of their knuckles,
# 28 mm clear at MCP 0.5). Why a whole-hand shaping and grasp: thumb, index and middle
# shaping alone look like the cycles, ring and little closing alone like FDMS FFFMM, and
# the selector fitted on such demos switches late (median 230 ms on the eval demos of
# all tasks, against 150 ms; synergies/selection_fit.py).
SCISSORS_REACH = (0.0, 0.0, -0.07)
SCISSORS_IN_FORKS = np.array([1.2, 0.3, 0.75, 0.3, 0.75, 0.3])
SCISSORS_RING_LITTLE_SHAPED = np.array([0.55, 0.5, 0.55, 0.5])
# Ring and little finger MCP, PIP on the handle bar; thumb MCP and index and middle PIP
# settle this much further in their forks as the hand closes.
SCISSORS_HANDLE_GRIP = np.array([1.45, 1.35, 1.25, 1.2])
SCISSORS_GRASP_SETTLE = np.array([0.05, 0.1, 0.1])
# Cycles: index/middle MCP open (extend) to these angles, turning the finger fork with
# them about the pin; each close flexes them this much past the grasp; the thumb MCP
# moves a little in its fork.
SCISSORS_OPEN_FINGERS = (0.15, 0.25)
SCISSORS_CLOSE_SQUEEZE = 0.15
SCISSORS_OPEN_THUMB = (0.0, 0.06)

# Spray: middle (MCP, PIP) and ring, little fingers close on the neck.
SPRAY_GRASP_MIDDLE = np.array([1.43, 1.26])
SPRAY_GRASP_FINGERS = np.array([1.42, 1.19, 1.17, 0.88])
# Pen: the four fingers' MCP, PIP round the barrel. Only the little finger closes past
# the barrel (it stops on it at ~1.05-1.15 / 1.1-1.2 rad) and squeezes it against the palm stop:
# a finger's servo gives its full ±0.1 N·m 0.02 rad past contact, ~4 N, and each
# finger that touches adds that (hand_assets/pen.py). The index, middle and ring curl
# round the barrel short of it; all stay under 0.3 rad past contact, so the
# loosened-grip control lets go. The grip holds still for PEN_GRASP_SETTLE before the
# lift: the finger servos close the PIPs at ~0.7 rad/s (force limit over damping), and
# a lift that starts earlier slides the barrel down the fist.
PEN_GRASP_FINGERS = np.array([1.3, 1.3, 1.35, 1.3, 1.35, 1.3, 1.3, 1.2])
PEN_GRASP_SETTLE = 1.3  # s
# The thumb prepares to this opposition, then clicks: its MCP flexes and it turns
# PEN_CLICK_TURN further into opposition, which brings the proximal phalanx lying across
# the pen's top down onto the knock (MCP flexion alone moves it ~2 mm per 0.1 rad
# there). The knock reaches 90 % at MCP 0.74-0.77; the targets stay close past it, so
# the thumb (4-9 N on the knock) does not push the pen down the fist with its full force.
PEN_CLICK_ROT = 0.6
PEN_CLICK_TURN = 0.15
PEN_CLICK_MCP = (0.80, 0.84)

_THUMB = HAND.finger_joint_indices("thumb")
_INDEX = HAND.finger_joint_indices("index")
_INDEX_MIDDLE = _INDEX + HAND.finger_joint_indices("middle")

# The phases the manipulation spans (from the first up to the next phase after the last).
MANIPULATE_PHASES: dict[str, tuple[str, ...]] = {
    "switch": ("press",),
    "scissors": ("cycle1", "cycle2", "cycle3"),
    "spray": ("pull",),
    "pen": ("click",),
}


@dataclass(frozen=True)
class Demo:
    """One demonstration: ``postures[i]`` (radians, HAND order) at time ``t[i]`` (s)."""

    name: str
    task: str
    t: np.ndarray  # (n,)
    postures: np.ndarray  # (n, 10)
    phases: tuple[tuple[str, int], ...]  # (phase name, first sample index)
    # Palm position offset from its start-keyframe position (world frame, m) at each
    # sample; the palm keeps its start orientation. The arm follows it by IK.
    palm_offset: np.ndarray | None = None

    @property
    def arm_path(self) -> np.ndarray:
        """(n, 3) palm offsets; zeros for a demonstration that keeps the arm still."""
        if self.palm_offset is None:
            return np.zeros((len(self.t), 3))
        return self.palm_offset

    @property
    def duration(self) -> float:
        return float(self.t[-1])


def demo_names() -> tuple[str, ...]:
    names = []
    for task in TASKS:
        names += [f"{task}-train-{i}" for i in range(TRAIN_COUNT)]
        names += [f"{task}-eval-{i}" for i in range(EVAL_COUNT)]
    return tuple(names)


def load_demo(name: str) -> Demo:
    if name not in demo_names():
        raise UnknownNameError("demo", name, demo_names())
    return generate_demo(name, name.split("-")[0], name)


class StyleLike(Protocol):
    """How an operator performs the scripts (:class:`synergies.datasets.styles.Style`)."""

    def keyframes(self, script: list[Keyframe], seed: str) -> list[Keyframe]: ...

    def perform(self, path: np.ndarray, tremor: np.ndarray) -> np.ndarray: ...


def generate_demo(name: str, task: str, seed: str, style: StyleLike | None = None) -> Demo:
    """``task``'s script with the random draws of the demo named ``seed``, performed in
    ``style`` (:mod:`synergies.datasets.styles`; None: as embedded), named ``name``."""
    rng = np.random.default_rng(zlib.crc32(seed.encode()))
    keyframes = _SCRIPTS[task](rng)
    if style is not None:
        keyframes = style.keyframes(keyframes, seed)
    return _render(name, task, keyframes, rng, style)


def manipulate_span(demo: Demo) -> tuple[int, int]:
    """First and one-past-last sample of the demonstration's manipulate phase(s)."""
    names = [name for name, _ in demo.phases]
    wanted = MANIPULATE_PHASES[demo.task]
    first = names.index(wanted[0])
    last = names.index(wanted[-1])
    end = demo.phases[last + 1][1] if last + 1 < len(names) else len(demo.t)
    return int(demo.phases[first][1]), int(end)


# A script is a list of (phase or None, duration s, target posture[, palm offset]):
# move to the target in ``duration`` with a minimum-jerk profile (the palm too, to its
# offset from the start, world frame; omitted: stays where it is); a phase name marks
# where a phase starts.
Keyframe = tuple[str | None, float, np.ndarray] | tuple[str | None, float, np.ndarray, np.ndarray]


def _jitter(rng: np.random.Generator, seconds: float) -> float:
    return seconds * float(rng.uniform(0.85, 1.15))


def _switch_script(rng: np.random.Generator) -> list[Keyframe]:
    grasp = SWITCH_GRASP.copy()
    grasp += rng.normal(0.0, [0.02, 0.01, 0.03, 0.03, 0.03, 0.03, 0.03, 0.03, 0.03, 0.03])
    press = grasp.copy()
    press[_THUMB[1]] = float(rng.uniform(*SWITCH_PRESS_MCP))
    reach = np.asarray(SWITCH_REACH)
    lifted = reach + np.array([0.0, 0.0, LIFT_HEIGHT])
    return [
        ("reach", _jitter(rng, 0.2), SWITCH_START),
        (None, _jitter(rng, 0.8), SWITCH_START, reach),
        ("grasp", _jitter(rng, 0.9), grasp),
        (None, _jitter(rng, 0.4), grasp),
        ("lift", _jitter(rng, 1.0), grasp, lifted),
        (None, _jitter(rng, 0.3), grasp),
        ("press", _jitter(rng, 0.6), press),
        (None, _jitter(rng, 0.3), press),
        (None, _jitter(rng, 0.5), grasp),
        ("hold", 1.2, grasp),
    ]


def _scissors_script(rng: np.random.Generator) -> list[Keyframe]:
    # The open hand above the scissors shapes for the forks and comes down (thumb,
    # index and middle drop into the forks, the handle bar rises into the palm); ring
    # and little fingers close on the bar (their servos turn them at most ~1.2 rad/s)
    # as the others settle in their forks; the arm lifts; index/middle open and close
    # the scissors three times; hold.
    shaped = np.concatenate([SCISSORS_IN_FORKS, SCISSORS_RING_LITTLE_SHAPED])
    shaped += rng.normal(0.0, 0.02, 10)
    held = shaped.copy()
    held[6:] = SCISSORS_HANDLE_GRIP + rng.normal(0.0, 0.03, 4)
    held[[_THUMB[1], _INDEX[1], _INDEX_MIDDLE[3]]] += SCISSORS_GRASP_SETTLE
    reach = np.asarray(SCISSORS_REACH)
    lifted = reach + np.array([0.0, 0.0, LIFT_HEIGHT])
    script: list[Keyframe] = [
        ("reach", _jitter(rng, 0.2), SCISSORS_START),
        (None, _jitter(rng, 0.6), shaped),
        (None, _jitter(rng, 0.9), shaped, reach),
        ("grasp", _jitter(rng, 0.2), shaped),
        (None, _jitter(rng, 0.9), held),
        (None, _jitter(rng, 0.4), held),
        ("lift", _jitter(rng, 1.0), held, lifted),
        (None, _jitter(rng, 0.3), held),
    ]
    for cycle in range(3):
        opened = held.copy()
        opened[_THUMB[1]] = held[_THUMB[1]] - float(rng.uniform(*SCISSORS_OPEN_THUMB))
        for i in _INDEX_MIDDLE[::2]:
            opened[i] = float(rng.uniform(*SCISSORS_OPEN_FINGERS))
        closed = held.copy()
        closed[:6] += rng.normal(0.0, 0.02, 6)
        for i in _INDEX_MIDDLE[::2]:
            closed[i] += SCISSORS_CLOSE_SQUEEZE
        script.append((f"cycle{cycle + 1}", _jitter(rng, 0.5), HAND.clamp(opened)))
        script.append((None, _jitter(rng, 0.12), HAND.clamp(opened)))
        script.append((None, _jitter(rng, 0.5), HAND.clamp(closed)))
        script.append((None, _jitter(rng, 0.12), HAND.clamp(closed)))
    script.append(("hold", 1.2, held))
    return script


def _spray_script(rng: np.random.Generator) -> list[Keyframe]:
    grasp = SPRAY_START.copy()
    grasp[list(_INDEX)] = SPRAY_INDEX_REST
    grasp[6:] = SPRAY_GRASP_FINGERS + rng.normal(0.0, 0.03, 6)[:4]
    grasp[4:6] = SPRAY_GRASP_MIDDLE + rng.normal(0.0, 0.03, 2)
    grasp[:2] += rng.normal(0.0, 0.02, 2)
    pull = grasp.copy()
    pull[_INDEX[0]] = float(rng.uniform(1.0, 1.12))
    pull[_INDEX[1]] = float(rng.uniform(1.55, 1.7))
    reach = np.asarray(SWITCH_REACH)
    lifted = reach + np.array([0.0, 0.0, LIFT_HEIGHT])
    return [
        ("reach", _jitter(rng, 0.2), SPRAY_START),
        (None, _jitter(rng, 0.8), SPRAY_START, reach),
        ("grasp", _jitter(rng, 0.8), grasp),
        (None, _jitter(rng, 0.4), grasp),
        ("lift", _jitter(rng, 1.0), grasp, lifted),
        (None, _jitter(rng, 0.3), grasp),
        ("pull", _jitter(rng, 0.5), pull),
        (None, _jitter(rng, 0.3), pull),
        (None, _jitter(rng, 0.5), grasp),
        ("hold", 1.2, grasp),
    ]


def _pen_script(rng: np.random.Generator) -> list[Keyframe]:
    # The paper's pen-knocking phases: grasp, (lift,) prepare the thumb's posture,
    # click downward on the top. The thumb waits extended beside the top while the
    # fist closes, then turns a little further into opposition and flexes down onto
    # the knock on its post (hand_assets/pen.py).
    grasp = PEN_START.copy()
    grasp[2:] = PEN_GRASP_FINGERS + rng.normal(0.0, 0.03, 8)
    grasp[_THUMB[0]] = float(rng.normal(0.5, 0.02))
    grasp[_THUMB[1]] = float(abs(rng.normal(0.0, 0.02)))
    prepare = grasp.copy()
    prepare[_THUMB[0]] = float(rng.normal(PEN_CLICK_ROT, 0.02))
    prepare[_THUMB[1]] = 0.05
    click = prepare.copy()
    click[_THUMB[1]] = float(rng.uniform(*PEN_CLICK_MCP))
    click[_THUMB[0]] += PEN_CLICK_TURN
    reach = np.asarray(SWITCH_REACH)
    lifted = reach + np.array([0.0, 0.0, LIFT_HEIGHT])
    return [
        ("reach", _jitter(rng, 0.2), PEN_START),
        (None, _jitter(rng, 0.8), PEN_START, reach),
        ("grasp", _jitter(rng, 0.8), grasp),
        (None, _jitter(rng, PEN_GRASP_SETTLE), grasp),
        ("lift", _jitter(rng, 1.0), grasp, lifted),
        (None, _jitter(rng, 0.3), grasp),
        ("click", _jitter(rng, 0.3), prepare),
        (None, _jitter(rng, 0.45), click),
        (None, _jitter(rng, 0.25), click),
        (None, _jitter(rng, 0.45), prepare),
        (None, _jitter(rng, 0.3), grasp),
        ("hold", 1.2, grasp),
    ]


_SCRIPTS = {
    "switch": _switch_script,
    "scissors": _scissors_script,
    "spray": _spray_script,
    "pen": _pen_script,
}


def _render(
    name: str, task: str, script: list[Keyframe], rng: np.random.Generator, style: StyleLike | None
) -> Demo:
    dt = 1.0 / RATE_HZ
    segments = []
    palm_segments = []
    phases: list[tuple[str, int]] = []
    current = script[0][2].copy()
    palm = np.zeros(3)
    moves_arm = False
    count = 0
    for keyframe in script:
        phase, duration, target = keyframe[0], keyframe[1], keyframe[2]
        palm_target = np.asarray(keyframe[3], dtype=float) if len(keyframe) > 3 else palm
        moves_arm = moves_arm or len(keyframe) > 3
        n = max(2, int(round(duration * RATE_HZ)))
        if phase is not None:
            phases.append((phase, count))
        s = np.arange(1, n + 1) / n
        blend = 10 * s**3 - 15 * s**4 + 6 * s**5  # minimum-jerk profile
        segments.append(current + np.outer(blend, target - current))
        palm_segments.append(palm + np.outer(blend, palm_target - palm))
        current = target.copy()
        palm = palm_target.copy()
        count += n
    palm_path = np.vstack([np.zeros((1, 3)), *palm_segments]) if moves_arm else None
    path = np.vstack([script[0][2][None, :], *segments])
    tremor = _tremor(rng, len(path) - 1)
    if style is None:
        path[1:] += tremor
    else:
        path = style.perform(path, tremor)
    path = HAND.clamp(path)
    t = np.arange(len(path)) * dt
    # Sample 0 is the start keyframe exactly; phase indices count from sample 1.
    shifted = tuple((phase, index + 1 if index else 0) for phase, index in phases)
    return Demo(name, task, t, path, shifted, palm_path)


def _tremor(rng: np.random.Generator, n: int) -> np.ndarray:
    """Smooth noise of about 5 mrad (white noise through a 150 ms moving average)."""
    width = 15
    white = rng.normal(0.0, 0.005 * np.sqrt(width), (n + width - 1, HAND.n_joints))
    kernel = np.ones(width) / width
    return np.column_stack(
        [np.convolve(white[:, j], kernel, mode="valid") for j in range(HAND.n_joints)]
    )
