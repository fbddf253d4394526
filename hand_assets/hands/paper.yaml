# The paper's 10-DoF humanoid hand on the UR3e, as a hand file (docs/hands.md).
# It resolves to synergies.hand.HAND itself: same joints, order, limits (read from
# hand_arm.xml), identity mapping, flat posture. Every other hand file is written
# the same way.
name: paper
description: the paper's 10-DoF humanoid hand on the UR3e
mjcf: ../hand_arm.xml         # paths are relative to this file
scene: ../scene_bare.xml      # the bare scene: hand and arm on the table
palm: palm
fingers:                      # in order; the synergy inputs are these joints
  - name: thumb
    joints: [thumb_rot, thumb_mcp]
    coupled: [thumb_ip]       # thumb IP = MCP / 1.1 by a joint equality
  - name: index
    joints: [index_mcp, index_pip]
    coupled: [index_dip]      # DIP = PIP / 1.1 by a joint equality
  - name: middle
    joints: [middle_mcp, middle_pip]
    coupled: [middle_dip]
  - name: ring
    joints: [ring_mcp, ring_pip]
    coupled: [ring_dip]
  - name: pinky
    joints: [pinky_mcp, pinky_pip]
    coupled: [pinky_dip]
mapping: identity             # the human hand posture is this hand's posture
