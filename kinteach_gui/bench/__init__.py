"""Benchmarks (SPEC §10): ``python -m kinteach_gui.bench [GROUP...]`` prints one JSON object per line."""
