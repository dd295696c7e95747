"""The MuJoCo tabletop world: robot, objects with semantic parts, cameras, rendering, scenarios."""
