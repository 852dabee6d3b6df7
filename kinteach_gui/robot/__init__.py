"""Robot models, kinematics, collision and scenes (no Qt)."""
