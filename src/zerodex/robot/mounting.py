"""How the hand sits on the arm: the flange-to-hand mount, the palm frame and the fingertip points.

Frames (all sites of the assembled model, names before the robot prefix):
    flange   link7's origin on the flange face; z out of the arm, along the fingers
    palm     the palm's centre on its surface; x to the fingertips, z out of the palm (the
             approach direction of a grasp), y towards the little finger
    tip_*    the centre of each fingertip (little, ring, middle, index, thumb)
"""

from __future__ import annotations

import numpy as np

from zerodex.geometry.se3 import T_from_R_t, compose

HAND_PREFIX = "hand/"
"""Name prefix of the hand's elements inside the robot (after the robot prefix)."""
FLANGE_SITE = "flange"
PALM_SITE = HAND_PREFIX + "palm"
FINGERTIP_SITES: dict[str, str] = {
    "little": HAND_PREFIX + "tip_little",
    "ring": HAND_PREFIX + "tip_ring",
    "middle": HAND_PREFIX + "tip_middle",
    "index": HAND_PREFIX + "tip_index",
    "thumb": HAND_PREFIX + "tip_thumb",
}

R_FLANGE_PALMMESH = np.array([[-1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, -1.0, 0.0]])
"""Rotation from the flange (link7, z out of the arm) to the palm mesh frame of robosuite's hand,
whose fingers point along -y and whose palm faces -x: it puts the fingers along the flange axis
(robosuite mounts the hand with the fingers pointing back into the arm)."""
R_PALMMESH_PALM = np.array([[0.0, 0.0, -1.0], [-1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
"""The palm frame's axes in the palm mesh frame."""
P_PALMMESH_PALM_M = np.array([-0.02, -0.065, -0.003])
"""The palm frame's origin in the palm mesh frame (metres): on the palm surface, at its centre."""

FINGERTIP_POINTS: dict[str, tuple[str, tuple[float, float, float]]] = {
    "tip_little": ("r_pinky_distal", (0.0, 0.034, -0.005)),
    "tip_ring": ("r_ring_distal", (-0.0007, 0.042, -0.005)),
    "tip_middle": ("r_middle_distal", (-0.0012, 0.045, -0.005)),
    "tip_index": ("r_index_distal", (-0.0011, 0.042, -0.005)),
    "tip_thumb": ("r_thumb_distal", (0.019, 0.0106, -0.006)),
}
"""Fingertip site -> (robosuite distal body, the tip's centre in that body, metres)."""

T_FLANGE_PALMMESH = T_from_R_t(R_FLANGE_PALMMESH, np.zeros(3))
"""4x4: the hand's root (palm mesh frame) in the flange frame; the mount has no offset."""
T_PALMMESH_PALM = T_from_R_t(R_PALMMESH_PALM, P_PALMMESH_PALM_M)
"""4x4: the palm frame in the palm mesh frame."""
T_FLANGE_PALM = compose(T_FLANGE_PALMMESH, T_PALMMESH_PALM)
"""4x4: the palm frame in the flange frame (constant: the hand is rigidly mounted)."""
