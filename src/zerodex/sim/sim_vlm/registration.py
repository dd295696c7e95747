"""Registers the simulated VLM as the "sim" family of `zerodex.vlm.make_backend`.

Imported by `zerodex.sim.sim_vlm`, so importing the simulated VLM is all it takes; `vlm/` itself
never imports `sim/`.
"""

from __future__ import annotations

from zerodex.vlm.backend import VLMBackend
from zerodex.vlm.errors import VLMConfigError
from zerodex.vlm.registry import BackendOptions, register_backend

#: The family name of the simulated VLM (also its backend's `name`).
SIM_BACKEND = "sim"


def build_simulated_vlm(options: BackendOptions) -> VLMBackend:
    """The simulated VLM over `options.truth` with its profile and seed; `VLMConfigError` without truth."""
    from zerodex.sim.sim_vlm.backend import SimulatedVLM

    if options.truth is None:
        raise VLMConfigError(
            "sim: the simulated VLM answers from a simulated capture's ground truth; pass --capture DIR "
            "(a capture written by the simulator)"
        )
    return SimulatedVLM(options.truth, profile=options.profile, seed=options.seed,
                        max_concurrency=options.max_concurrency, call_log=options.call_log)


register_backend(SIM_BACKEND, build_simulated_vlm)
