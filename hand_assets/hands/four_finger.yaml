# A four-fingered, 16-joint hand of Allegro/LEAP proportions (hand_assets/four_finger.py).
# No little finger: the human pinky has nowhere to go and is not used; the synergies
# and FDMS units of this hand are over its four fingers (docs/hands.md).
name: four_finger
description: four fingers, 16 joints, Allegro/LEAP proportions, no little finger
mjcf: four_finger.xml
scene: four_finger_scene.xml
palm: palm
fingers:
  - name: thumb
    joints: [thumb_rot, thumb_abd, thumb_mcp, thumb_ip]
  - name: index
    joints: [index_abd, index_mcp, index_pip, index_dip]
  - name: middle
    joints: [middle_abd, middle_mcp, middle_pip, middle_dip]
  - name: ring
    joints: [ring_abd, ring_mcp, ring_pip, ring_dip]
# The human hand posture (thumb_rot, thumb_mcp, MCP and PIP of each finger) -> this
# hand's joints: sum of weight x human joint (+ offset), clamped to the joint limits.
mapping:
  thumb_rot: {thumb_rot: 0.9}                 # opposition, on a 1.5 rad joint
  thumb_abd: {thumb_rot: 0.4, thumb_mcp: 0.2} # the opposed thumb also abducts palmar
  thumb_mcp: thumb_mcp
  thumb_ip: {thumb_mcp: 0.9}                  # the human thumb IP follows its MCP
  index_abd: {index_mcp: -0.1}                # fingers close together as they flex
  index_mcp: index_mcp
  index_pip: index_pip
  index_dip: {index_pip: 0.8}                 # the human DIP follows the PIP
  middle_abd: 0.0
  middle_mcp: middle_mcp
  middle_pip: middle_pip
  middle_dip: {middle_pip: 0.8}
  ring_abd: {ring_mcp: 0.1}
  ring_mcp: ring_mcp
  ring_pip: ring_pip
  ring_dip: {ring_pip: 0.8}
