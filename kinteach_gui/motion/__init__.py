"""Movement primitives and learning (numpy only)."""
