"""The published hold and task rules, pinned by literals and boundary cases on both sides.

The numbers come from the docs (README's Task panel, docs/reproduction.md,
hand_assets/README.md), never from the constants they check, so loosening a threshold
in the code breaks a test: slip at 15 mm or 15° from the grasp's reference pose, a drop
at 50 mm from it or on touching the support, lifted at 50 mm clear of the support,
1 s of hold after the manipulation, at least two digits touching, three scissors
cycles of >= 0.28 rad open and <= 0.10 rad closed.

A small model stands in for a scene: a hand (``palm`` with an index and a thumb
phalanx, free to be posed) around a ball on a table. Poses are set directly
(``mj_forward``: collision detection, no dynamics), so each case is exact.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from app.sim.hold import HoldMonitor
from app.sim.tasks import ScissorsDetector

BALL_R = 0.02
MODEL = f"""
<mujoco>
  <worldbody>
    <geom name="table" type="box" size="0.3 0.3 0.01" pos="0 0 -0.01"/>
    <body name="palm" pos="0 0 0.02">
      <freejoint name="palm_free"/>
      <geom type="box" size="0.005 0.04 0.08" pos="-{BALL_R + 0.003} 0 0"/>
      <body name="index_proximal">
        <geom type="box" size="0.005 0.04 0.08" pos="{BALL_R + 0.003} 0 0"/>
      </body>
      <body name="thumb_proximal">
        <geom type="box" size="0.04 0.005 0.08" pos="0 {BALL_R + 0.003} 0"/>
      </body>
    </body>
    <body name="ball" pos="0 0 {BALL_R}">
      <freejoint name="ball_free"/>
      <geom type="sphere" size="{BALL_R}" mass="0.1"/>
    </body>
  </worldbody>
</mujoco>
"""
START_Z = BALL_R


class Rig:
    """Poses the hand and the ball, then lets the monitor look at ``time``."""

    def __init__(self) -> None:
        self.model = mujoco.MjModel.from_xml_string(MODEL)
        self.data = mujoco.MjData(self.model)
        self.monitor = HoldMonitor(self.model, "ball")
        self.time = 0.0

    def pose(
        self,
        hand_z: float,
        ball_offset: tuple[float, float, float] = (0.0, 0.0, 0.0),
        ball_quat: tuple[float, float, float, float] = (1.0, 0.0, 0.0, 0.0),
        dt: float = 0.01,
    ) -> None:
        """Hand at height ``hand_z`` (its centre; the ball sits there, offset by
        ``ball_offset`` in the palm frame = the world frame here)."""
        self.data.qpos[0:3] = (0.0, 0.0, hand_z)
        self.data.qpos[3:7] = (1.0, 0.0, 0.0, 0.0)
        self.data.qpos[7:10] = np.array((0.0, 0.0, hand_z)) + ball_offset
        self.data.qpos[10:14] = ball_quat
        self.time += dt
        self.data.time = self.time
        mujoco.mj_forward(self.model, self.data)
        self.monitor.update(self.data)

    def lift(self, height: float = 0.08, steps: int = 8) -> None:
        for z in np.linspace(START_Z, START_Z + height, steps + 1)[1:]:
            self.pose(float(z))


def _quat_about(axis: tuple[float, float, float], degrees: float) -> tuple[float, ...]:
    a = np.asarray(axis, dtype=float)
    a /= np.linalg.norm(a)
    half = math.radians(degrees) / 2
    return (math.cos(half), *(math.sin(half) * a))


@pytest.fixture
def rig() -> Rig:
    r = Rig()
    r.pose(START_Z)  # on the table, in the hand
    r.monitor.mark_grasped(r.data)
    return r


def test_the_rig_holds_the_ball_in_three_digits_and_starts_on_the_table(rig: Rig) -> None:
    assert rig.monitor.touching_support
    assert rig.monitor.contacts.digits_touching(rig.data) == 3
    rig.lift()
    state = rig.monitor.state()
    assert state.lifted and not state.dropped and not state.slipped
    assert state.cause(actuated=True, signal_at=rig.time) == "not_held"


@pytest.mark.parametrize(("height_mm", "lifted"), [(49.0, False), (51.0, True)])
def test_lifted_at_50_mm_clear_of_the_support(rig: Rig, height_mm: float, lifted: bool) -> None:
    rig.lift(height_mm / 1000.0)
    assert rig.monitor.lifted is lifted
    assert rig.monitor.state().cause(actuated=True) == ("not_held" if lifted else "not_grasped")


def test_lifted_needs_the_object_off_its_support(rig: Rig) -> None:
    # A support 60 mm tall under the ball the whole way up: never lifted.
    model = mujoco.MjModel.from_xml_string(
        MODEL.replace('size="0.3 0.3 0.01" pos="0 0 -0.01"', 'size="0.3 0.3 0.2" pos="0 0 -0.2"')
    )
    rig.model, rig.data = model, mujoco.MjData(model)
    rig.monitor = HoldMonitor(model, "ball")
    for z in np.linspace(START_Z, START_Z + 0.06, 7):
        # The table top follows the ball up: it stays in contact.
        model.geom_pos[0, 2] = -0.2 + (z - START_Z) + 0.001
        rig.pose(float(z))
    assert rig.monitor.touching_support and not rig.monitor.lifted


@pytest.mark.parametrize(("drift_mm", "slipped"), [(14.0, False), (16.0, True)])
def test_slip_at_15_mm_from_the_grasp_reference(rig: Rig, drift_mm: float, slipped: bool) -> None:
    rig.lift()
    rig.pose(START_Z + 0.08, ball_offset=(0.0, 0.0, drift_mm / 1000.0))
    state = rig.monitor.state()
    assert state.slipped is slipped and not state.dropped
    assert state.drift_mm == pytest.approx(drift_mm, abs=1e-6)


@pytest.mark.parametrize(("angle_deg", "slipped"), [(14.0, False), (16.0, True)])
@pytest.mark.parametrize("axis", [(0, 0, 1), (1, 0, 0), (1, 2, 3)])
def test_slip_at_15_degrees_from_the_grasp_reference(
    rig: Rig, angle_deg: float, slipped: bool, axis: tuple[int, int, int]
) -> None:
    rig.lift()
    rig.pose(START_Z + 0.08, ball_quat=_quat_about(axis, angle_deg))
    state = rig.monitor.state()
    assert state.drift_deg == pytest.approx(angle_deg, abs=1e-6)
    assert state.slipped is slipped


def test_drift_counts_from_the_grasp_not_from_lift_off(rig: Rig) -> None:
    # 10 mm before lift-off and 6 mm after: 16 mm from the grasp's end, a slip (a
    # reference reset at lift-off would see 6 mm).
    rig.pose(START_Z + 0.002, ball_offset=(0.0, 0.0, -0.002))
    rig.pose(START_Z + 0.010, ball_offset=(0.0, 0.0, -0.010))
    for z in np.linspace(START_Z + 0.02, START_Z + 0.08, 4):
        rig.pose(float(z), ball_offset=(0.0, 0.0, -0.010))
    rig.pose(START_Z + 0.08, ball_offset=(0.0, 0.0, -0.016))
    assert rig.monitor.lifted and rig.monitor.slipped


@pytest.mark.parametrize(("drift_mm", "dropped"), [(49.0, False), (51.0, True)])
def test_a_drop_at_50_mm_from_the_reference_without_touching_the_table(
    rig: Rig, drift_mm: float, dropped: bool
) -> None:
    rig.lift(0.2)
    rig.pose(START_Z + 0.2, ball_offset=(0.0, 0.0, -drift_mm / 1000.0))
    assert not rig.monitor.touching_support
    assert rig.monitor.dropped is dropped
    assert rig.monitor.state().cause(actuated=True) == ("dropped" if dropped else "slipped")


def test_a_drop_on_touching_the_support_again(rig: Rig) -> None:
    rig.lift(0.03)
    assert rig.monitor.picked and not rig.monitor.lifted
    rig.pose(START_Z)  # back on the table
    assert rig.monitor.dropped
    assert rig.monitor.state().cause(actuated=False) == "dropped"


@pytest.mark.parametrize(("moved_mm", "cause"), [(40.0, "not_grasped"), (60.0, "dropped")])
def test_knocked_off_its_place_onto_the_table_is_dropped(
    rig: Rig, moved_mm: float, cause: str
) -> None:
    # The hand closes, the ball is pushed along the table top away from it (never picked up).
    rig.monitor = HoldMonitor(rig.model, "ball")
    rig.pose(START_Z)
    rig.data.qpos[0] = 0.3  # the hand out of the way
    rig.data.qpos[7] = moved_mm / 1000.0
    mujoco.mj_forward(rig.model, rig.data)
    rig.monitor.update(rig.data)
    assert rig.monitor.touching_support
    assert rig.monitor.state().cause(actuated=False) == cause


@pytest.mark.parametrize(("seconds", "cause"), [(0.05, "not_held"), (0.15, "dropped")])
def test_one_digit_touching_is_no_grip(rig: Rig, seconds: float, cause: str) -> None:
    rig.lift()
    # The ball moves off the palm and the thumb, against the index only (3 mm: no slip).
    steps = round(seconds / 0.01)
    for _ in range(steps):
        rig.pose(START_Z + 0.08, ball_offset=(0.003, -0.003, 0.0))
    assert rig.monitor.contacts.digits_touching(rig.data) == 1
    assert rig.monitor.state().cause(actuated=True, signal_at=0.0) == cause


@pytest.mark.parametrize(("seconds", "cause"), [(0.98, "not_held"), (1.02, "ok")])
def test_success_needs_one_second_of_hold_after_the_manipulation(
    rig: Rig, seconds: float, cause: str
) -> None:
    rig.lift()
    rig.monitor.mark_manipulated(rig.data)
    end = rig.time + seconds
    while rig.time < end - 1e-9:
        rig.pose(START_Z + 0.08, dt=min(0.01, end - rig.time))
    state = rig.monitor.state()
    assert state.cause(actuated=True) == cause
    # Without a marked manipulation the signal's latch time is the reference.
    assert state.cause(actuated=False) == "not_actuated"


class _Hinge:
    """A scissors detector fed hinge angles (the detector reads one qpos)."""

    def __init__(self) -> None:
        from app.sim.model import load_model

        self.model = load_model("scissors")
        self.data = mujoco.MjData(self.model)
        self.detector = ScissorsDetector(self.model)
        self.adr = int(self.model.joint("scissors_hinge").qposadr[0])

    def feed(self, *angles: float) -> int:
        for angle in angles:
            self.data.qpos[self.adr] = angle
            self.detector.update(self.data)
        return self.detector.cycles


@pytest.mark.parametrize(("cycles", "done"), [(2, False), (3, True)])
def test_three_scissors_cycles_are_needed(cycles: int, done: bool) -> None:
    hinge = _Hinge()
    assert hinge.feed(*([0.0, 0.3, 0.05] * cycles)) == cycles
    assert (hinge.detector.signal_at is not None) is done
    assert hinge.detector.status().text.startswith(f"scissors cycles {cycles}/3")


@pytest.mark.parametrize(("open_to", "counted"), [(0.27, 0), (0.29, 1)])
def test_a_cycle_opens_to_0_28_rad(open_to: float, counted: int) -> None:
    assert _Hinge().feed(0.0, open_to, 0.0) == counted


@pytest.mark.parametrize(("close_to", "counted"), [(0.11, 0), (0.15, 0), (0.09, 1)])
def test_a_cycle_closes_to_0_10_rad(close_to: float, counted: int) -> None:
    assert _Hinge().feed(0.0, 0.3, close_to) == counted
