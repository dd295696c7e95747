"""Named noise profiles of the simulated VLM, one TOML file each (package data)."""
