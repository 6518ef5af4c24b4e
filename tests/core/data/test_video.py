from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest
from PIL import Image

from dmt_core import InputError, Video
from dmt_core.testing import samples


def write_mp4(path: Path, frames: int = 7, fps: float = 12.0) -> Path:
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"mp4v"), fps, (64, 48))
    for i in range(frames):
        writer.write(np.full((48, 64, 3), i * 30, np.uint8))
    writer.release()
    return path


def test_image_folder(tmp_path: Path) -> None:
    folder = samples.write_sample_video(tmp_path / "frames")
    video = Video.open(folder)
    assert len(video) == samples.SAMPLE_FRAMES and video.size == samples.SAMPLE_SIZE
    assert video.fps == 24.0
    np.testing.assert_array_equal(video.frame(3), samples.sample_frames()[3])
    np.testing.assert_array_equal(np.stack(list(video)), samples.sample_frames())
    assert Video.open(folder, fps=6).fps == 6


def test_image_folder_natural_order(tmp_path: Path) -> None:
    for index in (10, 2, 1):
        Image.fromarray(np.full((4, 4, 3), index, np.uint8)).save(tmp_path / f"f{index}.png")
    (tmp_path / "notes.txt").write_text("not an image")
    video = Video.open(tmp_path)
    assert [int(f[0, 0, 0]) for f in video] == [1, 2, 10]


def test_image_folder_size_mismatch(tmp_path: Path) -> None:
    Image.fromarray(np.zeros((4, 4, 3), np.uint8)).save(tmp_path / "0.png")
    Image.fromarray(np.zeros((5, 4, 3), np.uint8)).save(tmp_path / "1.png")
    video = Video.open(tmp_path)
    with pytest.raises(InputError, match="all frames must match"):
        video.frame(1)


def test_mp4_file_streaming_and_random_access(tmp_path: Path) -> None:
    video = Video.open(write_mp4(tmp_path / "clip.mp4"))
    assert len(video) == 7 and video.size == (64, 48) and video.fps == pytest.approx(12)
    means = [frame.mean() for frame in video]
    assert np.allclose(means, [i * 30 for i in range(7)], atol=4)
    assert abs(video.frame(5).mean() - 150) < 4  # seek backwards after streaming
    assert abs(video.frame(-1).mean() - 180) < 4
    with pytest.raises(IndexError, match="outside"):
        video.frame(7)
    assert [f.mean() for f in video.frames(2, 6, 2)] == pytest.approx([60, 120], abs=4)


def test_gif(tmp_path: Path) -> None:
    frames = [Image.fromarray(np.full((20, 30, 3), 40 * i, np.uint8)) for i in range(4)]
    frames[0].save(tmp_path / "a.gif", save_all=True, append_images=frames[1:], duration=100)
    video = Video.open(tmp_path / "a.gif")
    assert len(video) == 4 and video.size == (30, 20)
    assert video.frame(2).shape == (20, 30, 3)


@pytest.mark.parametrize(
    ("make", "message"),
    [
        (lambda p: p / "missing.mp4", "does not exist"),
        (lambda p: (p / "empty").mkdir() or p / "empty", "holds no images"),
        (lambda p: (p / "text.mp4").write_text("hello") and p / "text.mp4", "cannot read video"),
    ],
)
def test_bad_inputs(tmp_path: Path, make, message) -> None:
    with pytest.raises(InputError, match=message):
        Video.open(make(tmp_path))


def test_bad_fps(tmp_path: Path) -> None:
    with pytest.raises(InputError, match="must be positive"):
        Video.open(samples.write_sample_video(tmp_path / "f"), fps=0)


def test_rotated_jpegs_read_as_their_decoded_size(tmp_path: Path) -> None:
    """EXIF-rotated photos: the header says 40 x 20, OpenCV decodes them turned, 20 x 40; every
    frame of such a folder must read (the size check before decoding counts pixels only)."""
    exif = Image.Exif()
    exif[274] = 6  # orientation: rotate 90 degrees
    for k in range(2):
        Image.new("RGB", (40, 20), (10 * k, 0, 0)).save(tmp_path / f"{k}.jpg", exif=exif)
    video = Video.open(tmp_path)
    assert video.size == (20, 40)
    assert video.frame(1).shape == (40, 20, 3)
