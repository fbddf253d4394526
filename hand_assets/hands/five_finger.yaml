# A five-fingered hand with 22 joints, Shadow-style (hand_assets/five_finger.py):
# each finger's DIP is tied to its PIP by a tendon (coupled: not a synergy input), the
# little finger has a metacarpal (cupping) joint, the thumb five joints. 18 inputs.
name: five_finger
description: five fingers, 22 joints (18 actuated), tendon-coupled distal joints
mjcf: five_finger.xml
scene: five_finger_scene.xml
palm: palm
fingers:
  - name: thumb
    joints: [thumb_rot, thumb_abd, thumb_mcp_abd, thumb_mcp, thumb_ip]
  - name: index
    joints: [index_abd, index_mcp, index_pip]
    coupled: [index_dip]
  - name: middle
    joints: [middle_abd, middle_mcp, middle_pip]
    coupled: [middle_dip]
  - name: ring
    joints: [ring_abd, ring_mcp, ring_pip]
    coupled: [ring_dip]
  - name: pinky
    joints: [pinky_cup, pinky_abd, pinky_mcp, pinky_pip]
    coupled: [pinky_dip]
mapping:
  thumb_rot: thumb_rot
  thumb_abd: {thumb_rot: 0.5}                 # the opposed thumb abducts palmar
  thumb_mcp_abd: 0.0
  thumb_mcp: {thumb_mcp: 0.6}                 # the human thumb's flexion shared by
  thumb_ip: {thumb_mcp: 1.0}                  # this thumb's MCP and IP
  index_abd: {index_mcp: -0.1}                # fingers close together as they flex
  index_mcp: index_mcp
  index_pip: index_pip
  middle_abd: 0.0
  middle_mcp: middle_mcp
  middle_pip: middle_pip
  ring_abd: {ring_mcp: 0.08}
  ring_mcp: ring_mcp
  ring_pip: ring_pip
  pinky_cup: {pinky_mcp: 0.35}                # the palm cups as the little finger flexes
  pinky_abd: {pinky_mcp: 0.15}
  pinky_mcp: pinky_mcp
  pinky_pip: pinky_pip
