"""The ``propagate`` masker: masks of every frame from one or a few keyframe masks."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import cv2
import numpy as np
import pytest
from click.testing import CliRunner

from dmt_cli.main import cli
from dmt_core import FrameRange, InputError, Video
from dmt_core.testing import MaskerContract, samples
from dmt_core.testing.maskers import region_j
from dmt_plugins.maskers.propagate import PropagatingMasker, blend


def sample_keyframes(tmp_path: Path) -> Path:
    """A folder of the sample clip's keyframe masks 0 and 4 (the contract's range 2:6 holds
    keyframe 4), for the maskers of keyframes' contract tests."""
    every = samples.write_sample_masks(tmp_path / "all")
    keys = tmp_path / "keys"
    keys.mkdir()
    for frame in (0, 4):
        name = f"{frame:05d}.png"
        (keys / name).write_bytes((every / name).read_bytes())
    return keys


class TestPropagatingMasker(MaskerContract):
    plugin = PropagatingMasker
    distribution = "dmt-sketch"
    masks_are_per_frame = False  # a range is propagated from its own keyframes

    def make_options(self, tmp_path: Path) -> Any:
        return PropagatingMasker.Options(folder=sample_keyframes(tmp_path))

    def test_follows_the_square(self, instance: Any, video: Video) -> None:
        found, truth = instance.masks(video), samples.sample_masks()
        assert min(region_j(f, t) for f, t in zip(found, truth, strict=True)) > 0.8


@pytest.fixture(scope="module")
def fish(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    return samples.write_demo_clip(tmp_path_factory.mktemp("fish"), frames=16, size=160)


def truth_of(masks: Path) -> np.ndarray:
    return np.stack([cv2.imread(str(p), 0) > 127 for p in sorted(masks.iterdir())])


def test_from_the_first_mask_it_follows_a_swimming_fish(fish) -> None:
    frames, masks = fish
    masker = PropagatingMasker(PropagatingMasker.Options(first=masks / "00000.png"))
    found = masker.masks(Video.open(frames))
    scores = [region_j(f, t) for f, t in zip(found, truth_of(masks), strict=True)]
    assert scores[0] == 1.0 and np.mean(scores[1:]) > 0.85, np.round(scores, 2)


def test_keyframes_anchor_and_run_both_ways(fish, tmp_path: Path) -> None:
    frames, masks = fish
    keys = tmp_path / "keys"
    keys.mkdir()
    for frame in (5, 12):
        (keys / f"{frame:05d}.png").write_bytes((masks / f"{frame:05d}.png").read_bytes())
    found = PropagatingMasker(PropagatingMasker.Options(folder=keys)).masks(Video.open(frames))
    truth = truth_of(masks)
    np.testing.assert_array_equal(found[[5, 12]], truth[[5, 12]])  # keyframes kept as given
    assert np.mean([region_j(f, t) for f, t in zip(found, truth, strict=True)]) > 0.85
    ranged = PropagatingMasker(PropagatingMasker.Options(folder=keys)).masks(
        Video.open(frames), FrameRange(8, 14)
    )
    np.testing.assert_array_equal(ranged[12 - 8], truth[12])
    with pytest.raises(InputError, match="no keyframe mask lies in frames 0:4"):
        PropagatingMasker(PropagatingMasker.Options(folder=keys)).masks(
            Video.open(frames), FrameRange(0, 4)
        )


def test_an_empty_keyframe_says_the_object_is_gone(fish, tmp_path: Path) -> None:
    """A correction that the object is not in a frame: frames nearest it are empty; a folder of
    empty keyframes only is refused in one line."""
    frames, masks = fish
    keys = tmp_path / "keys"
    keys.mkdir()
    (keys / "00000.png").write_bytes((masks / "00000.png").read_bytes())
    cv2.imwrite(str(keys / "00012.png"), np.zeros((160, 160), np.uint8))
    found = PropagatingMasker(PropagatingMasker.Options(folder=keys)).masks(Video.open(frames))
    truth = truth_of(masks)
    assert not found[7:].any()  # nearer the empty keyframe
    assert np.mean([region_j(f, t) for f, t in zip(found[:6], truth[:6], strict=True)]) > 0.85
    (keys / "00000.png").unlink()
    with pytest.raises(InputError, match=r"every keyframe mask in .* is empty"):
        PropagatingMasker(PropagatingMasker.Options(folder=keys)).masks(Video.open(frames))
    single = PropagatingMasker(PropagatingMasker.Options(first=keys / "00012.png"))
    with pytest.raises(InputError, match="is empty: it marks no pixel"):
        single.masks(Video.open(frames))


def square(side: int, size: int = 40) -> np.ndarray:
    mask = np.zeros((size, size), bool)
    start = (size - side) // 2
    mask[start : start + side, start : start + side] = True
    return mask


def test_keyframes_blend_with_no_seam() -> None:
    """Between a 10 px and a 30 px square the outline moves by the weights: 20 px halfway, the
    keyframe's own at weight 1 or 0; next to an empty keyframe, or between two that disagree on
    where the object is, the nearer one is taken."""
    small, large = square(10), square(30)
    assert (blend(small, large, 1.0) == small).all() and (blend(small, large, 0.0) == large).all()
    sides = [int(blend(small, large, w).sum(axis=0).max()) for w in (0.75, 0.5, 0.25)]
    assert sides == sorted(sides) and abs(sides[1] - 20) <= 1, sides
    empty = np.zeros_like(small)
    assert (blend(large, empty, 0.5) == large).all() and not blend(large, empty, 0.4).any()
    apart = np.roll(small, 15, axis=1)  # one chain lost the object: no blob between the two
    assert (blend(small, apart, 0.6) == small).all() and (blend(small, apart, 0.4) == apart).all()


def test_a_frame_between_keyframes_blends_both_propagations(fish, tmp_path: Path) -> None:
    """Keyframes 3 and 13: frame t is the blend of the chain forwards from 3 and the chain
    backwards from 13, weighted (13 - t) / 10; outside them, one chain."""
    from dmt_core.progress import ProgressStage

    frames, masks = fish
    keys = tmp_path / "keys"
    keys.mkdir()
    for frame in (3, 13):
        (keys / f"{frame:05d}.png").write_bytes((masks / f"{frame:05d}.png").read_bytes())
    masker = PropagatingMasker(PropagatingMasker.Options(folder=keys))
    video = Video.open(frames)
    found = masker.masks(video)
    truth, stage = truth_of(masks), ProgressStage(None, "test")
    ahead = dict(masker.chain(video, truth[3], 3, 13, stage))
    back = dict(masker.chain(video, truth[13], 13, 3, stage))
    for t in range(4, 13):
        np.testing.assert_array_equal(found[t], blend(ahead[t], back[t], (13 - t) / 10))
    np.testing.assert_array_equal(
        found[14:], [m for _, m in masker.chain(video, truth[13], 13, 16, stage)]
    )
    assert np.mean([region_j(f, t) for f, t in zip(found, truth, strict=True)]) > 0.85


def test_dmt_mask_writes_what_run_uses_and_run_takes_a_partial_folder(fish, tmp_path) -> None:
    frames, masks = fish
    out = tmp_path / "masks"
    result = CliRunner().invoke(
        cli, ["mask", str(frames), "--mask", str(masks / "00000.png"), "-o", str(out), "-q"]
    )
    assert result.exit_code == 0, result.output
    assert "(propagate)" in result.output
    assert sorted(p.name for p in out.iterdir()) == sorted(p.name for p in frames.iterdir())
    written = truth_of(out)
    assert np.mean([region_j(f, t) for f, t in zip(written, truth_of(masks), strict=True)]) > 0.85
    partial = tmp_path / "partial"
    partial.mkdir()
    (partial / "00000.png").write_bytes((masks / "00000.png").read_bytes())
    run = CliRunner().invoke(
        cli,
        [
            "run",
            str(frames),
            "--masks",
            str(partial),
            "-o",
            str(tmp_path / "run"),
            "--iterations",
            "2",
            "--strokes",
            "3",
            "--size",
            "48",
            "-q",
        ],
    )
    assert run.exit_code == 0, run.output
    import json

    record = json.loads((tmp_path / "run" / "run.json").read_text())
    assert record["plugins"]["masker"]["name"] == "propagate"
    complete = CliRunner().invoke(
        cli, ["mask", str(frames), "--masks", str(out), "-o", str(tmp_path / "again"), "-q"]
    )
    assert "(files)" in complete.output  # a folder with every frame's mask is read as it is


def test_an_option_of_the_masker_mask_chooses_is_taken_and_checked(fish, tmp_path) -> None:
    """``-O masker.KEY=VALUE`` beside ``--mask`` is for ``propagate`` (which ``--mask``
    chooses once the clip is open), not for the default masker; a bad value still stops the
    command before anything is written."""
    frames, masks = fish
    args = ["mask", str(frames), "--mask", str(masks / "00000.png"), "-q", "-o"]
    taken = CliRunner().invoke(cli, [*args, str(tmp_path / "a"), "-O", "masker.band=0.1"])
    assert taken.exit_code == 0, taken.output
    refused = CliRunner().invoke(cli, [*args, str(tmp_path / "b"), "-O", "masker.band=0.9"])
    assert refused.exit_code == 2 and "masker 'propagate' option 'band'" in refused.output
    assert not (tmp_path / "b").exists()
