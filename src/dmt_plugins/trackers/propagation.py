"""Carrying lost points along with their tracked neighbours.

A point that fails its checks (occluded, blurred, textureless) still has a position on the
moving surface: it moves like the reliable points around it. Keeping that estimate, instead of
freezing or dropping it, keeps the track usable once the point reappears and gives the
consistency loss a sensible correspondence.
"""

from __future__ import annotations

import numpy as np

NEIGHBOURS = 8


def carry_with_neighbours(
    previous: np.ndarray, current: np.ndarray, reliable: np.ndarray, lost: np.ndarray
) -> np.ndarray:
    """Positions for the ``lost`` points: their previous position plus the median displacement
    of their nearest ``reliable`` points (previous -> current). Returns (count(lost), 2)."""
    from scipy.spatial import cKDTree

    if not lost.any():
        return np.zeros((0, 2), np.float32)
    if not reliable.any():
        return previous[lost]
    anchors = previous[reliable]
    motion = current[reliable] - anchors
    k = min(NEIGHBOURS, len(anchors))
    _, nearest = cKDTree(anchors).query(previous[lost], k=k)
    nearest = nearest.reshape(len(nearest), k)
    return (previous[lost] + np.median(motion[nearest], axis=1)).astype(np.float32)
