"""The `zerodex` command: one typer app, a sub-app per noun (rig, sim, vlm, bench)."""

from zerodex.cli.app import app, main

__all__ = ["app", "main"]
