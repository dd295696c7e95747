"""Parameter dataclasses of object categories: real-world ranges, sampling and validation.

Each category's parameters are a frozen dataclass whose fields declare their range (metres,
kilograms) or their choices; defaults are the middle of the range.
"""

from __future__ import annotations

import dataclasses
from dataclasses import field

import numpy as np

from zerodex.sim.objects.errors import ObjectLibraryError


def ranged(lo: float, hi: float, default: float | None = None):
    """A float parameter drawn uniformly in [lo, hi]; the default is the middle of the range."""
    if not lo <= hi:
        raise ObjectLibraryError(f"parameter range [{lo}, {hi}] is empty")
    value = (lo + hi) / 2.0 if default is None else default
    return field(default=float(value), metadata={"range": (float(lo), float(hi))})


def choice(*options: str, default: str | None = None):
    """A string parameter drawn uniformly from `options`; the default is the first option."""
    return field(default=options[0] if default is None else default, metadata={"choices": tuple(options)})


def param_ranges(params_type) -> dict[str, tuple]:
    """{field: (lo, hi) or tuple of choices} of a parameter dataclass type."""
    out = {}
    for f in dataclasses.fields(params_type):
        if "range" in f.metadata:
            out[f.name] = f.metadata["range"]
        elif "choices" in f.metadata:
            out[f.name] = f.metadata["choices"]
    return out


def sample_params_of(params_type, rng: np.random.Generator):
    """Draw every field of `params_type` within its range, in field order (deterministic per rng)."""
    values = {}
    for f in dataclasses.fields(params_type):
        if "range" in f.metadata:
            lo, hi = f.metadata["range"]
            values[f.name] = float(rng.uniform(lo, hi))
        elif "choices" in f.metadata:
            opts = f.metadata["choices"]
            values[f.name] = opts[int(rng.integers(len(opts)))]
    return params_type(**values)


def validate_params(category: str, params) -> None:
    """Raise ObjectLibraryError naming the field and value when a parameter is out of its range."""
    for f in dataclasses.fields(params):
        v = getattr(params, f.name)
        if "range" in f.metadata:
            lo, hi = f.metadata["range"]
            if not (np.isfinite(v) and lo - 1e-12 <= v <= hi + 1e-12):
                raise ObjectLibraryError(
                    f"{category}: parameter {f.name}={v!r} is outside its range [{lo}, {hi}]"
                )
        elif "choices" in f.metadata and v not in f.metadata["choices"]:
            raise ObjectLibraryError(
                f"{category}: parameter {f.name}={v!r} is not one of {f.metadata['choices']}"
            )
