"""Benchmarks (docs/architecture.md, Benchmarks): ``python -m kinteach_gui.bench [GROUP...]`` prints one JSON object per line."""
