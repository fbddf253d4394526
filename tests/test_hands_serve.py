"""A hand whose MJCF (with a mesh) lives outside the repository, served by a real
``fdms serve --hand`` process: a raw websocket tab sees its two fingers' M/F controls,
its mesh drawn, toggles a finger to F and gets the FDMS of the other one."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest
import trimesh
from raw_tab import GUARD_SECONDS, RawTab
from test_hands import USER_MJCF

ROOT = Path(__file__).resolve().parents[1]

# test_hands.py's two-finger hand, its index proximal phalanx a mesh from meshes/.
MJCF = (
    USER_MJCF.replace('autolimits="true"/>', 'autolimits="true" meshdir="meshes"/>\n'
                      '  <asset><mesh name="phalanx" file="phalanx.stl"/></asset>')
    .replace('<geom type="capsule" fromto="0 0 0 0 0 0.04" size="0.008" mass="0.02"/>',
             '<geom type="mesh" mesh="phalanx" pos="0 0 0.02" mass="0.02"/>')
)  # fmt: skip

HAND = """
name: outside
mjcf: ../models/outside_hand.xml
palm: base
fingers:
  - {name: thumb, joints: [t_rot, t_flex]}
  - {name: index, joints: [f_mcp, f_pip]}
mapping:
  t_rot: thumb_rot
  t_flex: thumb_mcp
  f_mcp: index_mcp
  f_pip: index_pip
"""


def _text(message: dict) -> str:
    return json.dumps(message, default=str, ensure_ascii=False)


def _arrives(tab: RawTab, text: str, start: int, seconds: float) -> bool:
    """Whether a message with ``text`` arrives (from index ``start``) within ``seconds``."""
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        if any(text in _text(m) for m in tab.messages[start:]):
            return True
        time.sleep(0.02)
    return False


@pytest.fixture()
def hand_file(tmp_path: Path) -> Path:
    meshes = tmp_path / "models" / "meshes"
    meshes.mkdir(parents=True)
    trimesh.creation.box(extents=(0.016, 0.016, 0.04)).export(meshes / "phalanx.stl")
    (tmp_path / "models" / "outside_hand.xml").write_text(MJCF)
    path = tmp_path / "hands" / "hand.yaml"
    path.parent.mkdir()
    path.write_text(textwrap.dedent(HAND))
    assert ROOT not in path.resolve().parents
    return path


def test_the_served_model_has_its_mesh() -> None:
    assert 'type="mesh"' in MJCF and "meshdir" in MJCF  # the edits above took


def test_serve_a_hand_file_whose_mjcf_lives_outside_the_repository(hand_file: Path) -> None:
    command = [sys.executable, "-m", "app.cli", "serve", "--hand", str(hand_file),
               "--port", "0", "--source", "sliders"]  # fmt: skip
    server = subprocess.Popen(command, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                              text=True)  # fmt: skip
    try:
        assert server.stdout is not None
        # viser prints its banner first; the dashboard's own line follows (or EOF).
        for line in server.stdout:
            if line.startswith("fdms dashboard: "):
                break
        assert line.startswith("fdms dashboard: http://127.0.0.1:"), line
        assert "scene bare" in line and "hand outside" in line
        port = int(line.split("http://127.0.0.1:")[1].split()[0].strip("/"))
        with RawTab(f"ws://127.0.0.1:{port}") as tab:
            # The M/F controls are the hand's two fingers.
            assert tab.widget("Thumb", "GuiDropdownMessage")["props"]["options"] == ["M", "F"]
            tab.widget("Index", "GuiDropdownMessage")
            tab.wait_for(lambda m: "Grasp synergy MM · 4 joints" in _text(m))
            labels = {m.get("props", {}).get("label") for m in tab.messages}
            assert not labels & {"Middle", "Ring", "Pinky"}
            # The user's mesh body is drawn (its node under the simulated scene).
            tab.wait_for(lambda m: str(m.get("name", "")).endswith("/f1") and "Glb" in m["type"])
            # A tab's input counts once its session is registered, which the page is not
            # told: send the toggle again until the dashboard answers it.
            seen = False
            for _ in range(int(GUARD_SECONDS / 0.5)):
                mark = tab.mark()
                tab.set_value("Index", "F", "GuiDropdownMessage")
                if _arrives(tab, "FDMS MF · 2 joints", mark, 0.5):
                    seen = True
                    break
            assert seen, "the FDMS of the thumb alone never came"
    finally:
        server.send_signal(signal.SIGTERM)
        _, err = server.communicate(timeout=GUARD_SECONDS)
    assert server.returncode == 0, err
    assert "Traceback" not in err
