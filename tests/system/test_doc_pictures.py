"""The pictures in docs/formats.md are made here, by the players the tests use: each test draws
its strip and compares it with the committed file (so the docs cannot drift from what the
exporters write); ``DMT_WRITE_DOC_PICTURES=1 pytest tests/system/test_doc_pictures.py`` rewrites
them.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from dmt_core.testing import samples
from dmt_plugins.exporters.lottie import LottieExporter
from dmt_plugins.exporters.raster import PngFramesExporter
from tests.plugins.exporters.test_players import rlottie_frames
from tests.plugins.exporters.test_reveal import REVEAL, reveal_animation
from tests.plugins.exporters.test_style import STYLED, bars
from tests.support import REPO

IMAGES = REPO / "docs" / "images"
WRITE = os.environ.get("DMT_WRITE_DOC_PICTURES") == "1"
#: Mean absolute difference allowed against the committed picture, grey levels (players'
#: anti-aliasing differs slightly between CPUs).
SAME_WITHIN = 3.0


def strip(images: list[np.ndarray], gap: int = 4) -> np.ndarray:
    """Frames side by side on white, a thin grey frame around each."""
    tiles = []
    for image in images:
        tile = np.asarray(image, dtype=np.float64)
        if tile.ndim == 2:
            tile = np.repeat(tile[..., None], 3, axis=-1)
        tile = tile.copy()
        tile[[0, -1], :] = 160
        tile[:, [0, -1]] = 160
        tiles += [tile, np.full((tile.shape[0], gap, 3), 255.0)]
    return np.rint(np.concatenate(tiles[:-1], axis=1)).astype(np.uint8)


def check_picture(name: str, picture: np.ndarray) -> None:
    path = IMAGES / name
    if WRITE:
        IMAGES.mkdir(exist_ok=True)
        Image.fromarray(picture).save(path, optimize=True)
    assert path.exists(), f"{path} is missing: run with DMT_WRITE_DOC_PICTURES=1"
    committed = np.asarray(Image.open(path).convert("RGB"), dtype=np.float64)
    assert committed.shape == picture.shape, (committed.shape, picture.shape)
    off = float(np.abs(committed - picture).mean())
    assert off <= SAME_WITHIN, f"{name} differs from what the exporters draw by {off:.2f}"


def test_the_loop_picture(tmp_path: Path) -> None:
    """A gentle loop's last three frames and its first two, as rlottie plays them: the step
    from the last to the first is like any other."""
    animation = samples.loop_animation(count=4, reach=12)
    path = tmp_path / "loop.json"
    LottieExporter().export(animation, path, 10)
    frames = (7, 8, 9, 0, 1)
    shown = rlottie_frames(path, frames)
    check_picture("loop_seam.png", strip([shown[k] for k in frames]))


def test_the_reveal_picture(tmp_path: Path) -> None:
    """A draw-on reveal every three frames to the whole sketch, as rlottie plays it."""
    path = tmp_path / "reveal.json"
    LottieExporter(LottieExporter.Options(**REVEAL)).export(reveal_animation(), path, 10)
    frames = (0, 3, 6, 9, 12)
    shown = rlottie_frames(path, frames)
    check_picture("reveal.png", strip([shown[k] for k in frames]))


def test_the_style_picture(tmp_path: Path) -> None:
    """The same strokes plain, in a palette at half opacity on a dark page, and with butt
    caps on a transparent page (PNG frames, shown over white)."""
    looks = {
        "plain": {},
        "palette": STYLED,
        "butt": {
            "cap": "butt",
            "width_scale": 2.0,
            "background": "transparent",
            "colour": "#e4572e",
        },
    }
    tiles = []
    for name, options in looks.items():
        PngFramesExporter(PngFramesExporter.Options(**options)).export(bars(), tmp_path / name, 4)
        image = Image.open(tmp_path / name / "frame_00000.png").convert("RGBA")
        page = Image.new("RGBA", image.size, (255, 255, 255, 255))
        tiles.append(np.asarray(Image.alpha_composite(page, image).convert("RGB")))
    check_picture("style.png", strip(tiles))


def test_the_layers_picture(tmp_path: Path) -> None:
    """A Lottie as exported, and stroke 03 recoloured by its layer's keypath in rlottie."""
    rlottie = pytest.importorskip("rlottie_python", reason="pip install rlottie-python")
    path = tmp_path / "layers.json"
    LottieExporter().export(reveal_animation(), path, 10)
    red = rlottie.LottieAnimationProperty.LOTTIE_ANIMATION_PROPERTY_STROKECOLOR
    tiles = []
    for keypath in (None, "stroke 03.**"):
        with rlottie.LottieAnimation.from_file(str(path)) as player:
            if keypath:
                player.lottie_animation_property_override(red, keypath, 0.9, 0.1, 0.1)
            image = player.render_pillow_frame(frame_num=12).convert("RGBA")
        page = Image.new("RGBA", image.size, (255, 255, 255, 255))
        tiles.append(np.asarray(Image.alpha_composite(page, image).convert("RGB")))
    check_picture("layers.png", strip(tiles))


def test_the_budget_picture(tmp_path: Path) -> None:
    """The sample loop at 30 fps, one frame at the default tolerance and precision (39 KB)
    and at the coarsest pair a budget search falls back to (4 px, no decimals: 12 KB), as
    rlottie plays them."""
    tiles, sizes = [], []
    for name, options in (("fine", {}), ("coarse", {"tolerance": 4.0, "precision": 0})):
        path = tmp_path / f"{name}.json"
        LottieExporter(LottieExporter.Options(**options)).export(samples.loop_animation(), path, 30)
        tiles.append(rlottie_frames(path, (13,))[13])
        sizes.append(path.stat().st_size)
    assert sizes[1] < 0.4 * sizes[0], sizes  # what the caption in docs/formats.md says
    check_picture("budget.png", strip(tiles))
