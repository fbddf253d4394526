"""Operator styles: the embedded task demonstrations performed differently.

The training and evaluation demonstrations (:mod:`synergies.datasets.demos`) come from
one seeded generator, so a selector fitted on the first and scored on the second is
scored on the same operator. A :class:`Style` changes how the same scripts are
performed, the way another person would:

* ``timing``: every move takes this factor longer (1.3 = 30 % slower), and
  ``timing_spread`` adds an independent factor per move, uniform in ±spread, on top
  of the generator's own ±15 %;
* ``amplitude``: every keyframe's distance from the start posture scaled (the joint
  limits still clamp);
* ``tremor``: the generator's tremor (about 5 mrad) scaled;
* ``coupling``: finger enslaving -- each finger is pulled toward its neighbours by this
  share of their difference in flexion from the start (index-middle-ring-little, same
  joint; the thumb's MCP and the index MCP at half weight; the thumb's rotation is
  free). A finger that moves alone drags its neighbours by that share and is held back
  a little; fingers closing together are not changed. Human fingers are coupled like
  this (Häger-Ross & Schieber 2000: middle and ring the least independent);
* ``offsets_rad``: a constant per-joint offset, as a glove calibrated differently
  reads (the start sample included).

A style demonstration is named ``TASK-style-STYLE-I``: the random draws of
``TASK-eval-I`` (same keyframes, same tremor) performed in the named style, so its
figures differ from the evaluation demo's only by the style. The default ``Style()``
changes nothing: the embedded demonstrations come out bit for bit (tested).

What this cannot show: a different *script* (another way of doing the task) or a real
second person; the styles are parametric changes of one generator.
"""

from __future__ import annotations

import zlib
from dataclasses import dataclass, field

import numpy as np

from synergies.datasets import demos
from synergies.errors import FdmsError, UnknownNameError
from synergies.hand import HAND
from synergies.textfile import finite_number

STYLE_PREFIX = "style"
MAX_OFFSET_RAD = 0.3


def _coupling_matrix() -> np.ndarray:
    """(10, 10) graph Laplacian (negated) of the joint neighbours: row j times the
    motion is how far joint j is pulled toward its neighbours."""
    matrix = np.zeros((HAND.n_joints, HAND.n_joints))
    chain = ("index", "middle", "ring", "pinky")
    for a, b in zip(chain, chain[1:], strict=False):
        for ja, jb in zip(HAND.finger_joint_indices(a), HAND.finger_joint_indices(b), strict=True):
            matrix[ja, jb] = matrix[jb, ja] = 1.0
    thumb_mcp = HAND.finger_joint_indices("thumb")[1]
    index_mcp = HAND.finger_joint_indices("index")[0]
    matrix[thumb_mcp, index_mcp] = matrix[index_mcp, thumb_mcp] = 0.5
    return matrix - np.diag(matrix.sum(axis=1))


COUPLING = _coupling_matrix()


@dataclass(frozen=True)
class Style:
    """How an operator performs the scripts; the default is the embedded generator's."""

    name: str = "default"
    timing: float = 1.0
    timing_spread: float = 0.0
    amplitude: float = 1.0
    tremor: float = 1.0
    coupling: float = 0.0
    offsets_rad: tuple[float, ...] = field(default=(0.0,) * HAND.n_joints)

    def __post_init__(self) -> None:
        if not (self.name.isascii() and self.name.isalnum() and self.name.islower()):
            raise FdmsError(f"style name {self.name!r} must be lower-case letters and digits")
        if self.name in ("train", "eval", STYLE_PREFIX):
            raise FdmsError(f"style name {self.name!r} is reserved (a demo split)")
        bounds = {"timing": (0.5, 2.0), "timing_spread": (0.0, 0.5), "amplitude": (0.5, 1.5),
                  "tremor": (0.0, 10.0), "coupling": (0.0, 0.5)}  # fmt: skip
        for what, (low, high) in bounds.items():
            value = getattr(self, what)
            if finite_number(value) is None:  # also an int beyond a float's range
                raise FdmsError(f"style {what} {value!r:.60} must be a finite number")
            if not low <= value <= high:
                raise FdmsError(f"style {what} {value} must be in [{low}, {high}]")
        offsets = tuple(finite_number(v) for v in self.offsets_rad)
        if len(offsets) != HAND.n_joints or not all(
            v is not None and abs(v) <= MAX_OFFSET_RAD for v in offsets
        ):
            raise FdmsError(
                f"style offsets_rad must be {HAND.n_joints} numbers within ±{MAX_OFFSET_RAD} rad"
            )
        object.__setattr__(self, "offsets_rad", offsets)

    @property
    def description(self) -> str:
        """What differs from the training demonstrations, in words."""
        parts = []
        if self.timing != 1.0:
            parts.append(f"every move ×{self.timing:g} in time")
        if self.timing_spread:
            low, high = 1 - self.timing_spread, 1 + self.timing_spread
            parts.append(f"each move a further ×{low:g}–{high:g} at random")
        if self.amplitude != 1.0:
            parts.append(f"amplitude ×{self.amplitude:g}")
        if self.tremor != 1.0:
            parts.append(f"tremor ×{self.tremor:g} (≈{5 * self.tremor:g} mrad)")
        if self.coupling:
            parts.append(f"neighbouring fingers follow {100 * self.coupling:g} %")
        if any(self.offsets_rad):
            largest = max(abs(v) for v in self.offsets_rad)
            parts.append(f"calibration offsets up to {largest:g} rad")
        return ", ".join(parts) or "none (the embedded generator)"

    # -- the two places the generator asks (synergies.datasets.demos.generate_demo) ------
    def keyframes(self, script: list[demos.Keyframe], seed: str) -> list[demos.Keyframe]:
        """Timing and amplitude applied to a script (unchanged by the default style)."""
        if self.timing == 1.0 and not self.timing_spread and self.amplitude == 1.0:
            return script

        # A generator of its own, so the script's and the tremor's draws stay the same.
        rng = np.random.default_rng(zlib.crc32(f"{seed}|timing".encode()))
        start = script[0][2]
        out: list[demos.Keyframe] = []
        for keyframe in script:
            phase, seconds, target = keyframe[0], keyframe[1], keyframe[2]
            seconds *= self.timing * float(rng.uniform(1 - self.timing_spread,
                                                       1 + self.timing_spread))  # fmt: skip
            target = start + self.amplitude * (target - start)
            out.append((phase, seconds, target, *keyframe[3:]))  # type: ignore[arg-type]
        return out

    def perform(self, path: np.ndarray, tremor: np.ndarray) -> np.ndarray:
        """The smooth path with coupling, the tremor scaled, the offsets (before the
        joint limits clamp). The default style adds the tremor as the generator does."""
        out = path.copy()
        if self.coupling:
            out += self.coupling * ((path - path[0]) @ COUPLING.T)
        out[1:] += tremor if self.tremor == 1.0 else self.tremor * tremor
        if any(self.offsets_rad):
            out += np.asarray(self.offsets_rad)
        return out


DEFAULT_STYLE = Style()
# A calibration that reads each joint a few hundredths of a radian off (fixed, signed).
OTHER_CALIBRATION = (0.06, -0.05, 0.08, -0.06, 0.05, 0.07, -0.07, 0.06, -0.05, 0.08)

STYLES: dict[str, Style] = {
    s.name: s
    for s in (
        Style("slow", timing=1.3),
        Style("fast", timing=0.7),
        Style("uneven", timing_spread=0.3),
        Style("small", amplitude=0.75),
        Style("large", amplitude=1.25),
        Style("tremor", tremor=3.0),
        Style("coupled", coupling=0.2),
        Style("offset", offsets_rad=OTHER_CALIBRATION),
        # All at once, milder each: another operator, not one exaggerated trait.
        Style(
            "other",
            timing=1.15,
            timing_spread=0.2,
            amplitude=0.85,
            tremor=2.0,
            coupling=0.15,
            offsets_rad=OTHER_CALIBRATION,
        ),  # fmt: skip
    )
}


def style_names() -> tuple[str, ...]:
    return tuple(STYLES)


def get_style(name: str) -> Style:
    if name not in STYLES:
        raise UnknownNameError("style", name, STYLES)
    return STYLES[name]


def style_demo_name(task: str, style: str, index: int) -> str:
    return f"{task}-{STYLE_PREFIX}-{style}-{index}"


def style_demo_names(style: str | None = None) -> tuple[str, ...]:
    """``TASK-style-STYLE-I`` for every task, style (or the one given) and eval index."""
    styles = style_names() if style is None else (get_style(style).name,)
    return tuple(
        style_demo_name(task, s, i)
        for s in styles
        for task in demos.TASKS
        for i in range(demos.EVAL_COUNT)
    )


def load_style_demo(name: str) -> demos.Demo:
    """``TASK-style-STYLE-I``: ``TASK-eval-I``'s draws performed in style STYLE."""
    parts = name.split("-")
    if len(parts) != 4 or parts[1] != STYLE_PREFIX or name not in style_demo_names():
        raise UnknownNameError("style demo", name, style_demo_names())
    task, _, style, index = parts
    return demos.generate_demo(name, task, f"{task}-eval-{index}", get_style(style))


def style_demos(task: str, style: str, count: int = demos.EVAL_COUNT) -> list[demos.Demo]:
    if task not in demos.TASKS:
        raise UnknownNameError("task", task, demos.TASKS)
    if not 0 <= count <= demos.EVAL_COUNT:
        raise FdmsError(f"style demo count {count} must be in 0..{demos.EVAL_COUNT}")
    return [load_style_demo(style_demo_name(task, style, i)) for i in range(count)]
