"""Named RGBA colours of the object library, chosen to look like real household items."""

from __future__ import annotations

COLOURS: dict[str, tuple[float, float, float, float]] = {
    "white": (0.92, 0.92, 0.90, 1.0),
    "cream": (0.93, 0.89, 0.78, 1.0),
    "black": (0.10, 0.10, 0.11, 1.0),
    "dark_grey": (0.22, 0.22, 0.24, 1.0),
    "grey": (0.50, 0.50, 0.52, 1.0),
    "steel": (0.70, 0.71, 0.73, 1.0),
    "red": (0.78, 0.12, 0.12, 1.0),
    "dark_red": (0.50, 0.06, 0.08, 1.0),
    "orange": (0.95, 0.50, 0.08, 1.0),
    "yellow": (0.96, 0.82, 0.16, 1.0),
    "banana_yellow": (0.96, 0.86, 0.30, 1.0),
    "green": (0.16, 0.58, 0.22, 1.0),
    "apple_green": (0.55, 0.78, 0.25, 1.0),
    "dark_green": (0.10, 0.35, 0.16, 1.0),
    "blue": (0.14, 0.34, 0.80, 1.0),
    "light_blue": (0.45, 0.70, 0.92, 1.0),
    "navy": (0.10, 0.14, 0.38, 1.0),
    "purple": (0.48, 0.22, 0.62, 1.0),
    "pink": (0.92, 0.52, 0.66, 1.0),
    "brown": (0.45, 0.28, 0.14, 1.0),
    "wood": (0.72, 0.52, 0.30, 1.0),
    "cardboard": (0.70, 0.55, 0.36, 1.0),
    "paper": (0.95, 0.95, 0.93, 1.0),
    "tan": (0.82, 0.72, 0.55, 1.0),
    "silver_foil": (0.80, 0.80, 0.84, 1.0),
    "clear_plastic": (0.75, 0.88, 0.95, 0.55),
}


def colour(name: str) -> tuple[float, float, float, float]:
    """The RGBA of a named colour (KeyError for an unknown name)."""
    return COLOURS[name]


def palette(*names: str) -> list[tuple[float, float, float, float]]:
    """The RGBA colours of several names, in order."""
    return [COLOURS[n] for n in names]


def shade(rgba, factor: float) -> tuple[float, float, float, float]:
    """A darker (factor < 1) or lighter (factor > 1) version of `rgba`, alpha kept."""
    r, g, b, a = rgba
    return (min(1.0, r * factor), min(1.0, g * factor), min(1.0, b * factor), a)
