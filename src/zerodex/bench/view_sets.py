"""Which cameras the grounding benchmark uses for each view count: subsets of one 5-camera render.

2 = front_left + left, otherwise the first n cameras of the default rig (3 = front_left,
front_right, left; 5 = + right, back).
"""

from __future__ import annotations

from collections.abc import Sequence

from zerodex.errors import ZeroDexError

#: Rig size the scenes are rendered with; smaller view counts use subsets of it.
FULL_RIG_CAMERAS = 5
#: The 2-view subset: the stereo-left camera and the left side view. The default 2-camera rig is
#: the stereo pair itself, whose 10 cm baseline (about 6 degrees between rays at the table) makes
#: it a depth sensor rather than a multi-view rig; the benchmark's stereo baseline covers it.
TWO_VIEWS = ("front_left", "left")


def view_sets(views: Sequence[int]) -> dict[int, tuple[str, ...]]:
    """View count -> camera names (module docstring): 2 = front_left + left, otherwise the first n
    cameras of the default rig (3 = front_left, front_right, left; 5 = + right, back)."""
    from zerodex.sim.cameras import default_rig

    if not views:
        raise ZeroDexError(f"bench grounding: --views needs at least one view count (2 to {FULL_RIG_CAMERAS})")
    full = default_rig(n_cameras=FULL_RIG_CAMERAS).names
    out = {}
    for n in views:
        if not 2 <= int(n) <= FULL_RIG_CAMERAS:
            raise ZeroDexError(f"bench grounding: --views entries must be 2 to {FULL_RIG_CAMERAS}, got {n}")
        out[int(n)] = TWO_VIEWS if int(n) == 2 else tuple(full[: int(n)])
    return out

