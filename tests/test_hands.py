"""Hand files: the paper's hand as data, the two other built-in hands, any user MJCF.

Each built-in hand compiles, its bare scene steps through the mapped Feix grasps with
no MuJoCo warning, and its committed MJCF equals a fresh generation. A hand file's
mistakes are one-line errors naming the file and the key.
"""

from __future__ import annotations

import subprocess
import sys
import textwrap
from pathlib import Path

import mujoco
import numpy as np
import pytest

from app.sim.simulation import Simulation
from hand_assets.handfile import BUILTIN_HANDS, builtin_hand_path, load_hand
from synergies.datasets import grasp_targets
from synergies.errors import FdmsError
from synergies.hand import HAND
from synergies.handfile import HandFileError

ROOT = Path(__file__).resolve().parents[1]
NEW_HANDS = ("four_finger", "five_finger")


def test_the_paper_hand_file_is_the_paper_hand_itself() -> None:
    loaded = load_hand(builtin_hand_path("paper"))
    assert loaded.description is HAND
    assert loaded.actuators == tuple(f"act_{j}" for j in HAND.joints)
    assert loaded.scene_file.name == "scene_bare.xml"


def test_the_four_finger_hand_has_sixteen_joints_four_per_digit_and_no_little_finger() -> None:
    hand = load_hand(builtin_hand_path("four_finger")).description
    assert hand.fingers == ("thumb", "index", "middle", "ring")
    assert hand.n_joints == 16
    assert all(len(hand.finger_joint_indices(f)) == 4 for f in hand.fingers)
    assert not any(hand.coupled)
    assert hand.mapping is not None and not hand.mapping.matrix[:, 8:].any()  # no pinky


def test_the_five_finger_hand_has_22_joints_with_coupled_distal_joints() -> None:
    loaded = load_hand(builtin_hand_path("five_finger"))
    hand = loaded.description
    model = mujoco.MjModel.from_xml_path(str(loaded.spec.mjcf))
    assert model.njnt == 22 and hand.n_joints == 18 and model.nu == 18
    assert [c for c in hand.coupled if c] == [
        ("index_dip",),
        ("middle_dip",),
        ("ring_dip",),
        ("pinky_dip",),
    ]
    assert set(hand.joints).isdisjoint(j for c in hand.coupled for j in c)


@pytest.mark.parametrize("name", NEW_HANDS)
def test_limits_come_from_the_compiled_mjcf(name: str) -> None:
    loaded = load_hand(builtin_hand_path(name))
    model = mujoco.MjModel.from_xml_path(str(loaded.spec.mjcf))
    for i, joint in enumerate(loaded.description.joints):
        np.testing.assert_array_equal(
            model.joint(joint).range, [loaded.description.lower[i], loaded.description.upper[i]]
        )
        actuator = model.actuator(loaded.actuators[i])
        assert model.joint(actuator.trnid[0]).name == joint


@pytest.mark.parametrize("name", NEW_HANDS)
def test_the_bare_scene_steps_through_the_mapped_grasps_with_no_warnings(name: str) -> None:
    loaded = load_hand(builtin_hand_path(name))
    hand = loaded.description
    with Simulation("bare", loaded) as sim:
        assert not sim.has_arm
        for posture in grasp_targets():
            target = hand.from_human(posture)
            sim.set_hand_target(target)
            sim.run_for(0.3)
        final = sim.snapshot().hand_q
        assert sim.warnings() == {}
    # The servos reached the last grasp (the coupled joints follow without fighting).
    assert np.max(np.abs(final - target)) < 0.1


def test_the_coupled_distal_joint_follows_its_pip_through_the_tendon() -> None:
    loaded = load_hand(builtin_hand_path("five_finger"))
    with Simulation("bare", loaded) as sim:
        q = loaded.description.flat_posture()
        q[loaded.description.joint_index("index_pip")] = 1.2
        sim.set_hand_target(q)
        sim.run_for(1.0)
        pip = sim.data.joint("index_pip").qpos[0]
        dip = sim.data.joint("index_dip").qpos[0]
    assert pip == pytest.approx(1.2, abs=0.05) and dip == pytest.approx(pip, abs=0.03)


def test_a_task_scene_with_another_hand_is_a_one_line_error() -> None:
    with pytest.raises(FdmsError, match="built for the paper's hand.*--scene bare"):
        Simulation("switch", load_hand(builtin_hand_path("four_finger")))


def test_generate_check_passes_on_the_committed_hands() -> None:
    done = subprocess.run(
        [sys.executable, "-m", "hand_assets.generate", "--check"],
        cwd=ROOT,
        capture_output=True,
        text=True,
    )
    assert done.returncode == 0, done.stderr
    assert {f"{n}.yaml" for n in BUILTIN_HANDS} <= {
        p.name for p in (ROOT / "hand_assets/hands").iterdir()
    }


def test_generate_check_notices_a_stale_hand(tmp_path: Path) -> None:
    """Negative control: a changed committed hand file is reported."""
    out = tmp_path / "assets"
    subprocess.run([sys.executable, "-m", "hand_assets.generate", "--out", str(out)],
                   cwd=ROOT, check=True, capture_output=True)  # fmt: skip
    stale = out / "hands/four_finger.xml"
    stale.write_text(stale.read_text().replace('kp="3"', 'kp="4"'))
    done = subprocess.run(
        [sys.executable, "-m", "hand_assets.generate", "--check", "--out", str(out)],
        cwd=ROOT,
        capture_output=True,
        text=True,
    )
    assert done.returncode == 1 and "hands/four_finger.xml" in done.stderr


# ---- a user's hand: MJCF outside the repository, and every mistake -------------------------
USER_MJCF = """
<mujoco model="tmp_hand">
  <compiler angle="radian" autolimits="true"/>
  <default><joint damping="0.05" armature="0.001"/></default>
  <worldbody>
    <body name="base" pos="0 0 0.3">
      <geom type="box" size="0.03 0.01 0.04" pos="0 0 0.04" mass="0.2"/>
      <body name="t1" pos="0.03 0 0.02">
        <joint name="t_rot" axis="0 0 -1" range="0 1.4"/>
        <geom type="capsule" fromto="0 0 0 0.03 0 0.03" size="0.008" mass="0.02"/>
        <body name="t2" pos="0.03 0 0.03">
          <joint name="t_flex" axis="0 -1 0" range="0 1.2"/>
          <geom type="capsule" fromto="0 0 0 0 0 0.03" size="0.007" mass="0.02"/>
        </body>
      </body>
      <body name="f1" pos="0 0 0.08">
        <joint name="f_mcp" axis="1 0 0" range="0 1.5"/>
        <geom type="capsule" fromto="0 0 0 0 0 0.04" size="0.008" mass="0.02"/>
        <body name="f2" pos="0 0 0.04">
          <joint name="f_pip" axis="1 0 0" range="0 1.6"/>
          <joint name="f_free" axis="0 1 0"/>
          <geom type="capsule" fromto="0 0 0 0 0 0.03" size="0.007" mass="0.02"/>
        </body>
      </body>
    </body>
  </worldbody>
  <actuator>
    <position name="a_rot" joint="t_rot" kp="2" ctrlrange="0 1.4"/>
    <position name="a_flex" joint="t_flex" kp="2" ctrlrange="0 1.2"/>
    <position name="a_mcp" joint="f_mcp" kp="2" ctrlrange="0 1.5"/>
    <position name="a_pip" joint="f_pip" kp="2" ctrlrange="0 1.6"/>
  </actuator>
</mujoco>
"""

USER_HAND = """
name: two_digit
mjcf: {mjcf}
palm: base
fingers:
  - {{name: thumb, joints: [t_rot, t_flex]}}
  - {{name: index, joints: [f_mcp, f_pip]}}
mapping:
  t_rot: thumb_rot
  t_flex: {{thumb_mcp: 1.2}}
  f_mcp: index_mcp
  f_pip: {{index_pip: 0.9, offset: 0.05}}
"""


def write_user_hand(folder: Path, mjcf_folder: Path, hand: str = USER_HAND) -> Path:
    mjcf_folder.mkdir(parents=True, exist_ok=True)
    (mjcf_folder / "tmp_hand.xml").write_text(USER_MJCF)
    folder.mkdir(parents=True, exist_ok=True)
    relative = Path("..") / mjcf_folder.name / "tmp_hand.xml"
    path = folder / "hand.yaml"
    path.write_text(textwrap.dedent(hand).format(mjcf=relative))
    return path


def test_a_hand_file_whose_mjcf_lives_outside_the_repository(tmp_path: Path) -> None:
    path = write_user_hand(tmp_path / "hands", tmp_path / "models")
    assert ROOT not in path.resolve().parents
    loaded = load_hand(path)
    hand = loaded.description
    assert hand.joints == ("t_rot", "t_flex", "f_mcp", "f_pip")
    assert hand.fingers == ("thumb", "index")
    np.testing.assert_array_equal(hand.upper, [1.4, 1.2, 1.5, 1.6])
    assert loaded.actuators == ("a_rot", "a_flex", "a_mcp", "a_pip")
    q = hand.from_human(np.full(10, 1.0))
    np.testing.assert_allclose(q, [1.0, 1.2, 1.0, 0.95])
    with Simulation("bare", loaded) as sim:  # no start keyframe: the flat posture
        sim.set_hand_target(q)
        sim.run_for(0.5)
        assert sim.warnings() == {}


@pytest.mark.parametrize(
    ("edit", "key", "message"),
    [
        (("f_pip", "f_pipp"), "fingers[1] (index).joints", "joint 'f_pipp' is not in tmp_hand.xml"),
        (("[f_mcp, f_pip]", "[f_mcp, t_flex]"), "fingers[1] (index).joints",
         "joint 't_flex' is also in finger 'thumb'"),
        (("[f_mcp, f_pip]", "[]"), "fingers[1] (index).joints", "finger 'index' has no joints"),
        (("f_mcp: index_mcp", "f_mcp: index_mcp\n  f_dip: 0.1"), "mapping.f_dip",
         "'f_dip' is not a joint of any finger"),
        (("f_mcp: index_mcp", "f_mcp: index_mpc"), "mapping.f_mcp",
         "'index_mpc' is not a human joint"),
        (("f_pip", "f_free"), "fingers", "joint 'f_free' in tmp_hand.xml has no limits"),
        (("palm: base", "palm: hand"), "palm", "body 'hand' is not in tmp_hand.xml"),
        (("  f_mcp: index_mcp\n", ""), "mapping", "no entry for joint 'f_mcp'"),
        (("name: index,", "name: index, human: thumb,"), "fingers[1] (index).human",
         "human finger 'thumb' already stands for 'thumb'"),
        (("name: two_digit", "name: two_digit\nflat: {{f_mcp: 2.0}}"), "flat.f_mcp",
         "2 is outside the joint's range 0 1.5"),
        (("name: two_digit", "name: two_digit\ncolour: red"), "colour", "unknown key"),
    ],
)  # fmt: skip
def test_each_mistake_is_one_line_naming_the_file_and_key(
    tmp_path: Path, edit: tuple[str, str], key: str, message: str
) -> None:
    text = textwrap.dedent(USER_HAND)
    assert edit[0] in text
    path = write_user_hand(tmp_path / "h", tmp_path / "m", text.replace(*edit))
    with pytest.raises(HandFileError) as caught:
        load_hand(path)
    error = str(caught.value)
    assert "\n" not in error
    assert error.startswith(f"{path}: {key}: "), error
    assert message in error


def test_bad_limits_in_the_mjcf_are_one_line(tmp_path: Path) -> None:
    path = write_user_hand(tmp_path / "h", tmp_path / "m")
    mjcf = tmp_path / "m/tmp_hand.xml"
    mjcf.write_text(USER_MJCF.replace('range="0 1.5"', 'range="1.5 0"'))
    with pytest.raises(
        HandFileError,
        match=r"hand.yaml: fingers: joint .f_mcp. in tmp_hand.xml has range 1.5 0: lower must be below upper",
    ) as e:
        load_hand(path)
    assert "\n" not in str(e.value)


def test_an_mjcf_mujoco_cannot_load_is_one_line(tmp_path: Path) -> None:
    path = write_user_hand(tmp_path / "h", tmp_path / "m")
    (tmp_path / "m/tmp_hand.xml").write_text(USER_MJCF.replace("</worldbody>", ""))
    with pytest.raises(HandFileError, match=r"hand.yaml: mjcf: MuJoCo cannot load ") as e:
        load_hand(path)
    assert "\n" not in str(e.value)


def test_the_cli_prints_a_bad_hand_file_as_one_line_exit_2(tmp_path: Path) -> None:
    text = textwrap.dedent(USER_HAND).replace("f_pip]", "t_rot]")
    path = write_user_hand(tmp_path / "h", tmp_path / "m", text)
    done = subprocess.run(
        [sys.executable, "-m", "app.cli", "table", "--hand", str(path)],
        cwd=ROOT,
        capture_output=True,
        text=True,
    )
    assert done.returncode == 2 and done.stdout == ""
    assert done.stderr.count("\n") == 1
    assert "joint 't_rot' is also in finger 'thumb'" in done.stderr
