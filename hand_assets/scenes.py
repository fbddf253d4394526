"""The scenes: start poses and task objects, one ``SceneSpec`` each."""

from __future__ import annotations

from hand_assets import pen, scissors, spray, switch
from hand_assets.scene import SceneSpec

# Arm start pose (solved once with mink for the palm at (0.28, -0.12, 0.15) m, thumb
# up, fingers pointing along +x): palm vertical beside the task object.
SIDE_GRASP_ARM_Q = (1.8021, -1.5177, 2.3644, -0.8467, 0.2313, 0.0)
# Pick-up tasks start 7 cm back from that pose (palm at (0.28, -0.19, 0.15) m, same
# orientation; solved with mink); the demonstrations reach in by SWITCH_REACH.
PRE_GRASP_ARM_Q = (1.7282, -1.308465, 2.1011, -0.796407, 0.157407, 0.003753)
OPEN_HAND = (0.3, 0.0, 0.1, 0.1, 0.1, 0.1, 0.1, 0.1, 0.1, 0.1)
# Switch start: open hand around the handle, thumb partly opposed above the button.
SWITCH_START = (0.5, 0.0, 0.1, 0.1, 0.1, 0.1, 0.1, 0.1, 0.1, 0.1)

# Scissors: the open hand starts 7 cm above the grasp pose (palm at (0.28, -0.12,
# 0.22) m, same orientation; solved with mink) and comes down onto the scissors.
SCISSORS_PRE_GRASP_ARM_Q = (1.802104, -1.738453, 2.156943, -0.418526, 0.231303, 3.5e-05)
SCISSORS_START = OPEN_HAND
# The hand posture at which the scissors' forks are placed round the fingers at the grasp
# pose (thumb half opposed, index and middle half curled, ring and little open: the
# handle bar rises palmar of them as the hand comes down).
SCISSORS_IN_FORKS = (1.2, 0.3, 0.75, 0.3, 0.75, 0.3, 0.1, 0.1, 0.1, 0.1)
# Pen start: open hand around the barrel, thumb slightly opposed above the top.
PEN_START = (0.4, 0.0, 0.1, 0.1, 0.1, 0.1, 0.1, 0.1, 0.1, 0.1)
# Spray start: open hand by the neck, thumb flat beside the head.
SPRAY_START = (0.05, 0.0, 0.1, 0.1, 0.1, 0.1, 0.1, 0.1, 0.1, 0.1)
# The trigger is placed by the index pad in a tight curl (MCP 0.9, PIP 1.5), deep in
# front of the pump stem, where the grasp's resting index (0.5, 1.0) does not reach.
SPRAY_INDEX_AT_TRIGGER = (0.05, 0.0, 0.9, 1.5, 0.1, 0.1, 0.1, 0.1, 0.1, 0.1)

SCENE_SPECS: tuple[SceneSpec, ...] = (
    SceneSpec("bare", "hand and arm only", SIDE_GRASP_ARM_Q, OPEN_HAND),
    SceneSpec(
        "switch",
        "push switch: pick the handle off its pedestal, press the head button with the thumb",
        PRE_GRASP_ARM_Q,
        SWITCH_START,
        build_objects=switch.build,
        add_sections=switch.add_sections,
        object_arm_q=SIDE_GRASP_ARM_Q,
    ),
    SceneSpec(
        "scissors",
        "scissors: come down onto them, fingers into the forks, lift, open and close three times",
        SCISSORS_PRE_GRASP_ARM_Q,
        SCISSORS_START,
        build_objects=scissors.build,
        add_sections=scissors.add_sections,
        object_arm_q=SIDE_GRASP_ARM_Q,
        object_hand_q=SCISSORS_IN_FORKS,
    ),
    SceneSpec(
        "pen",
        "click pen: pick it out of its cup in a fist, click the top with the thumb",
        PRE_GRASP_ARM_Q,
        PEN_START,
        build_objects=pen.build,
        add_sections=pen.add_sections,
        object_arm_q=SIDE_GRASP_ARM_Q,
    ),
    SceneSpec(
        "spray",
        "spray bottle: pick it up by the neck, pull the trigger with the index finger",
        PRE_GRASP_ARM_Q,
        SPRAY_START,
        build_objects=spray.build,
        add_sections=spray.add_sections,
        object_arm_q=SIDE_GRASP_ARM_Q,
        object_hand_q=SPRAY_INDEX_AT_TRIGGER,
    ),
)
