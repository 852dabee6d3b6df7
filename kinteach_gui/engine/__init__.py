"""The worker-thread engine that owns the robot backend (no Qt)."""
