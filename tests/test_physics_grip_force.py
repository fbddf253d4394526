"""The grip's force, not the scene, holds each task object (issue 17, points 1-4).

For every task and every evaluation demonstration:

* the raw demonstration succeeds, squeezing at mid-hold at most 20x the object's weight
  (median over the demos: the total hand–object normal force, ``mj_contactForce``),
  and carrying it by friction: contact normals carry at most 25 % of it (nothing rests
  on a phalanx from above);
* with every hand servo's force taken away once the object is lifted, or the holding
  (F) fingers' from the manipulation on, the object is lost: ``dropped`` or
  ``slipped``, never ``ok`` and never still "held" -- and physically so, at mid-hold:
  it has sunk past the slip limit and the contacts' friction no longer carries it.
  The pen and the scissors fall out of the fist; the switch and the spray sink
  22-37 mm (by mid-hold) onto the limp, still curled fingers and hang there by the handle's head or
  the trigger, their weight on the contact normals (a servo hand whose power is cut
  keeps its shape, so would a real one: that is lost from the grip, not held);
* no contact between the hand and a task object is excluded.

The thresholds are literals from the docs (README, hand_assets/README.md), not the
constants of the code they check.
"""

from __future__ import annotations

import statistics

import mujoco
import pytest

from app.sim.perturb import parse_release
from app.sim.posture_sequence import ServoRelease, replay_demo
from app.sim.simulation import Simulation
from synergies.datasets.demos import EVAL_COUNT, load_demo

TASKS = ("switch", "scissors", "spray", "pen")
MAX_GRIP_TO_WEIGHT = 20.0
# A power grasp of an upright handle carries ~0 of the weight by contact normals (the
# switch, the spray, the scissors: 0-4 %); a pen hanging by its knock on the index ~65 %.
MAX_NORMALS_SHARE = 0.25
LOST = {"dropped", "slipped"}
SLIP_MM = 15.0  # hand_assets/README.md: drift relative to the palm that is a slip
# At mid-hold a grip's friction carries the weight (0.90-1.08 of it over the eval demos
# of the four tasks); with the servos' force gone, at most 0.58 (the switch hanging by
# its head; the spray at most 0.28, the pen and the scissors ~0).
MAX_RELEASED_FRICTION_SHARE = 0.75


def _replay(task: str, index: int, perturb: str | None = None):
    demo = load_demo(f"{task}-eval-{index}")
    with Simulation(task) as sim:
        release = None
        if perturb is not None:
            spec = parse_release(perturb, demo, sim.hand)
            release = ServoRelease(spec.start, spec.joints)
        return replay_demo(sim, demo, release=release)


@pytest.mark.parametrize("task", TASKS)
def test_raw_demos_succeed_with_a_squeeze_of_a_real_hand(task: str) -> None:
    results = [_replay(task, i) for i in range(EVAL_COUNT)]
    causes = [r.status.cause for r in results]
    assert causes == ["ok"] * EVAL_COUNT, causes
    ratios = [r.grip.to_weight for r in results if r.grip is not None]
    assert len(ratios) == EVAL_COUNT
    assert statistics.median(ratios) <= MAX_GRIP_TO_WEIGHT, ratios
    # A grip at all: the hand carries at least the object's weight in normal force.
    assert min(ratios) >= 1.0, ratios
    # By friction: nothing rests on a phalanx or hangs on a finger by a lug.
    shares = [round(r.grip.normals_share, 3) for r in results if r.grip is not None]
    assert max(shares) <= MAX_NORMALS_SHARE, shares
    # Held still, the hand's contact forces, normals and friction, carry the weight.
    carried = [round(r.grip.lift_n / r.grip.weight_n, 3) for r in results if r.grip is not None]
    assert all(abs(c - 1.0) <= 0.05 for c in carried), carried


@pytest.mark.parametrize("perturb", ["release", "release:holding"])
@pytest.mark.parametrize("index", range(EVAL_COUNT))
@pytest.mark.parametrize("task", TASKS)
def test_without_the_servos_force_the_object_is_lost(task: str, index: int, perturb: str) -> None:
    result = _replay(task, index, perturb)
    status = result.status
    assert status.cause in LOST, status
    assert not status.success
    # Not only by the hold monitor's rules: the object has moved in the hand and the
    # grip's friction no longer carries it (it fell, or it hangs by a lug).
    assert status.detail["object_drift_mm"] > SLIP_MM, status.detail
    assert result.grip is not None
    assert result.grip.friction_share <= MAX_RELEASED_FRICTION_SHARE, result.grip


@pytest.mark.parametrize("task", TASKS)
def test_no_contact_between_the_hand_and_an_object_is_excluded(task: str) -> None:
    with Simulation(task) as sim:
        model = sim.model
        hold = sim.detector.hold
        assert hold is not None
        hand = {
            int(model.geom_bodyid[g]) for g in range(model.ngeom) if hold.contacts.digit[g] >= 0
        }
        objects = hold.contacts.object_bodies
    for x in range(model.nexclude):
        sig = int(model.exclude_signature[x])
        a, b = sig >> 16, sig & 0xFFFF
        pair = {a, b}
        assert not (pair & hand and pair & objects), (
            mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, a),
            mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, b),
        )
