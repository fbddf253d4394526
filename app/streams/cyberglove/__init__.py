"""CyberGlove wire protocol (pure parsing) and a command session over any byte transport."""
