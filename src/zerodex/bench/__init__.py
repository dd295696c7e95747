"""Benchmarks and metrics; the only place besides `sim/` that may read simulator ground truth."""
