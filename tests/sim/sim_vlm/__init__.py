"""Tests of the simulated VLM (zerodex.sim.sim_vlm)."""
