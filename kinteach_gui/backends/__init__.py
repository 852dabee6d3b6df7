"""Robot backends: the simulation and real-robot adapters behind one protocol (no Qt)."""
