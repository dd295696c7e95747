"""The simulated VLM: answers VLM queries from simulator ground truth through a seeded noise profile."""
