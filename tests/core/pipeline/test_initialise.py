"""The initial trajectories: where a stroke's track is lost, it moves on with the object."""

from __future__ import annotations

import numpy as np

from dmt_core.data.tracks import Tracks
from dmt_core.pipeline.initialisation.initialise import filled_paths, object_frames


def moving_square(frames: int = 10, step: int = 4, side: int = 12) -> np.ndarray:
    """(T, 64, 64) masks of a square moving right by ``step`` px a frame."""
    masks = np.zeros((frames, 64, 64), bool)
    for t in range(frames):
        masks[t, 20 : 20 + side, 2 + step * t : 2 + step * t + side] = True
    return masks


def test_object_frames_are_box_centres_and_sides_held_over_empty_masks() -> None:
    masks = moving_square()
    masks[3] = False
    boxes = object_frames(masks)
    assert np.allclose(boxes[0], [2 + 5.5, 20 + 5.5, 12])
    assert np.allclose(boxes[4], [2 + 16 + 5.5, 25.5, 12])
    assert np.allclose(boxes[3], boxes[2]) or np.allclose(boxes[3], boxes[4])
    assert np.allclose(object_frames(np.zeros((2, 8, 8), bool)), [[0, 0, 1]] * 2)


def test_a_lost_track_moves_on_with_the_object_box() -> None:
    """A point on the square, tracked for 4 frames then lost: held where it was lost in canvas
    pixels (the old fill, and with no boxes), carried on by the square's box with them; the
    tracked frames are unchanged either way and the filled ones weigh less."""
    masks = moving_square()
    positions = np.zeros((10, 1, 2), np.float32)
    positions[:, 0] = [[8 + 4 * t, 24] for t in range(10)]
    visible = np.zeros((10, 1), bool)
    visible[:4] = True
    tracks = Tracks(positions, visible, fps=10.0, size=(64, 64))
    held, trust = filled_paths(tracks, np.array([0]))
    carried, _ = filled_paths(tracks, np.array([0]), object_frames(masks))
    assert np.allclose(held[4:, 0], [20, 24])  # stays where it was last seen
    assert np.allclose(carried[:, 0], positions[:, 0])  # moves on with the square
    assert np.allclose(held[:4], carried[:4])
    assert (trust[:4] == 1).all() and (trust[4:] < 1).all()
