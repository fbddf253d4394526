"""Source kinds: synthetic glove, UDP JointState, LSL inlet, CyberGlove serial and Wi-Fi."""
