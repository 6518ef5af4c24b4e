"""A run's output folder: the files ``dmt run`` writes there, named once for every reader (the
report, evaluation, ``dmt batch``, the studio), and the saved masks among them.

The object masks a run used, on its canvas, saved beside the animation (``masks.npz``) so
that ``dmt report`` and ``dmt eval`` see the masks the sketch was made with (propagated or
chosen automatically) without making them again.

Format: ``masks`` uint8, the (F, S, S) bool masks bit-packed along the last axis
(``numpy.packbits``); ``shape`` int64 (3,); ``masker`` the masker's name (a 0-d string).
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from dmt_core.data.archive import read_arrays
from dmt_core.data.atomic import atomic_path
from dmt_core.errors import DmtError, FormatError

ANIMATION_NAME = "animation.dmt"
TRACKS_NAME = "tracks.npz"
RECORD_NAME = "run.json"
CHECKPOINT_NAME = "checkpoint.npz"
MASKS_NAME = "masks.npz"


def save_canvas_masks(path: str | os.PathLike[str], masks: np.ndarray, masker: str) -> None:
    """Write (F, S, S) bool ``masks`` made by the masker named ``masker``, atomically."""
    masks = np.asarray(masks, bool)
    with atomic_path(path, force=True, keep_suffix=True) as temp:
        np.savez_compressed(
            temp,
            masks=np.packbits(masks, axis=-1),
            shape=np.asarray(masks.shape, np.int64),
            masker=np.asarray(masker),
        )


def load_canvas_masks(path: str | os.PathLike[str]) -> tuple[np.ndarray, str]:
    """(F, S, S) bool masks and the masker's name; a damaged file is refused in one line."""
    where = f"masks file {str(Path(path))!r}"
    try:
        data = read_arrays(path, where)
        shape = tuple(int(v) for v in data["shape"])
        packed, masker = data["masks"], str(data["masker"])
        if len(shape) != 3:
            raise ValueError(f"shape {shape} is not (F, S, S)")
        masks = np.unpackbits(packed, axis=-1, count=shape[-1]).astype(bool)
        if masks.shape != shape:
            raise ValueError(f"holds {masks.shape}, says {shape}")
    except DmtError:
        raise  # the archive's own checks name the file
    except (OSError, KeyError, ValueError, EOFError) as error:
        raise FormatError(f"{where} is damaged: {error}") from None
    return masks, masker
