"""The ``sam`` masker and the promptable-segmenter path of ``select``: a small segmenter of SAM 2's
interface, exported by the same recipe docs/pipeline.md gives for SAM 2, run through the real
loading, contract checks and prompting code; the ONNX files against the torch model; the
quality score's fallback; bad files."""

from __future__ import annotations

import logging
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import pytest
from click.testing import CliRunner

from dmt_cli.main import cli
from dmt_core.data.video import Video
from dmt_core.errors import InputError, PluginError
from dmt_core.testing import MaskerContract, samples
from dmt_core.testing.maskers import region_j
from dmt_plugins.maskers.prompting import Follower, FollowSettings, interior_points
from dmt_plugins.maskers.sam import SamMasker
from dmt_plugins.maskers.segmenter import OnnxSegmenter, Prompt
from tests.plugins.maskers.test_propagate import sample_keyframes, truth_of
from tests.support.onnx_models import (
    SEGMENTER_SIDE,
    TinyImageEncoder,
    TinyMaskDecoder,
    TorchSegmenter,
    export_by_the_sam2_recipe,
    export_tiny_segmenter,
    export_wrong_model,
)


@pytest.fixture(scope="module")
def files(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    return export_tiny_segmenter(tmp_path_factory.mktemp("segmenter"))


@pytest.fixture(scope="module")
def fish(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    return samples.write_demo_clip(tmp_path_factory.mktemp("fish"), frames=16, size=160)


class TestSamMasker(MaskerContract):
    plugin = SamMasker
    distribution = "dmt-sketch"
    masks_are_per_frame = False  # a range is followed from its own keyframes

    @pytest.fixture(autouse=True)
    def _files(self, files: tuple[Path, Path]) -> None:
        self.encoder, self.decoder = files

    def make_options(self, tmp_path: Path) -> Any:
        keys = sample_keyframes(tmp_path)
        return SamMasker.Options(encoder=self.encoder, decoder=self.decoder, folder=keys)

    def test_follows_the_square(self, instance: Any, video: Video) -> None:
        found, truth = instance.masks(video), samples.sample_masks()
        assert min(region_j(f, t) for f, t in zip(found, truth, strict=True)) > 0.8


def test_dmt_mask_follows_the_fish_from_its_first_mask(files, fish, tmp_path: Path) -> None:
    frames, masks = fish
    encoder, decoder = files
    out = tmp_path / "out"
    result = CliRunner().invoke(
        cli,
        [
            "mask",
            str(frames),
            "--masker",
            "sam",
            "--mask",
            str(masks / "00000.png"),
            "-O",
            f"masker.encoder={encoder}",
            "-O",
            f"masker.decoder={decoder}",
            "-o",
            str(out),
        ],
    )
    assert result.exit_code == 0, result.output
    found, truth = truth_of(out), truth_of(masks)
    # The tiny model takes the fish's dark outline too (the true masks leave it out).
    assert min(region_j(f, t) for f, t in zip(found, truth, strict=True)) > 0.6


def test_a_box_and_a_click_use_the_segmenter_when_given(files, fish, tmp_path: Path) -> None:
    frames, masks = fish
    encoder, decoder = files
    out = tmp_path / "out"
    result = CliRunner().invoke(
        cli,
        [
            "mask",
            str(frames),
            "--box",
            "0,60,85,100",
            "--point",
            "+40,80",
            "-O",
            f"masker.encoder={encoder}",
            "-O",
            f"masker.decoder={decoder}",
            "-o",
            str(out),
        ],
    )
    assert result.exit_code == 0, result.output
    found, truth = truth_of(out), truth_of(masks)
    assert min(region_j(f, t) for f, t in zip(found, truth, strict=True)) > 0.6
    empty = CliRunner().invoke(
        cli,
        [
            "mask",
            str(frames),
            "--box",
            "120,5,150,40",
            "-O",
            f"masker.encoder={encoder}",
            "-O",
            f"masker.decoder={decoder}",
            "-o",
            str(tmp_path / "none"),
        ],
    )
    assert empty.exit_code != 0 and "found no object in the box on frame 0" in empty.output
    assert not (tmp_path / "none").exists()


class Recording:
    """A segmenter that keeps every answer of the one it wraps."""

    def __init__(self, inner: Any) -> None:
        self.inner, self.answers = inner, []

    def encode(self, frame: np.ndarray) -> Any:
        return self.inner.encode(frame)

    def decode(self, features: Any, prompt: Prompt, size: tuple[int, int]):
        answer = self.inner.decode(features, prompt, size)
        self.answers.append(answer)
        return answer


def test_the_files_follow_as_the_torch_model_does(files, fish) -> None:
    """Parity: the same prompting code driving the exported files and the torch modules they
    came from asks the same questions and gets the same answers: logits within 1e-3 (they are
    200 x a feature distance, so 5e-6 in float32 distances), scores within 1e-6, masks equal
    but where a logit is within that of 0 (whichever CPU)."""
    frames, masks = fish
    video, key = Video.open(frames), truth_of(masks)[0]
    onnx = Recording(OnnxSegmenter(*files))
    torch_model = Recording(TorchSegmenter(TinyImageEncoder(), TinyMaskDecoder(), SEGMENTER_SIDE))
    exported = Follower(onnx).masks(video, {0: key}, 0, len(video))
    original = Follower(torch_model).masks(video, {0: key}, 0, len(video))
    assert len(onnx.answers) == len(torch_model.answers) >= len(video) - 1
    for (a, score_a), (b, score_b) in zip(onnx.answers, torch_model.answers, strict=True):
        assert np.abs(a - b).max() < 1e-3 and abs(score_a - score_b) < 1e-6
        assert np.abs(b[(a > 0) != (b > 0)]).max(initial=0) < 1e-3
    assert (exported != original).sum() <= 0.001 * exported.size


def test_a_lost_object_is_noticed_and_found_again(files, fish, tmp_path, caplog) -> None:
    frames, masks = fish
    gone = tmp_path / "gone"
    gone.mkdir()
    for index, path in enumerate(sorted(frames.iterdir())):
        image = cv2.imread(str(path))
        if index == 6:  # the fish is hidden for a frame
            image[:] = 255
        cv2.imwrite(str(gone / path.name), image)
    truth = truth_of(masks)
    follower = Follower(OnnxSegmenter(*files))
    with caplog.at_level(logging.INFO, logger="dmt.maskers"):
        found = follower.masks(Video.open(gone), {0: truth[0]}, 0, len(truth))
    assert "scored 1 frames under 0.50 (first [6])" in caplog.text
    assert not found[6].any()
    assert min(region_j(f, t) for f, t in zip(found[7:], truth[7:], strict=True)) > 0.6


class GrowingSegmenter:
    """A scripted segmenter: the mask is the prompt's box grown by 6 px, scored 0.9 while it is
    under 60 px wide and 0.1 after (the prompts from its own masks drift, the anchor's not)."""

    def encode(self, frame: np.ndarray) -> None:
        return None

    def decode(self, features: None, prompt: Prompt, size: tuple[int, int]):
        width, height = size
        x0, y0, x1, y1 = (round(v) for v in prompt.box)
        logits = np.full((height, width), -1.0, np.float32)
        logits[max(0, y0 - 6) : y1 + 6, max(0, x0 - 6) : x1 + 6] = 1.0
        return logits, 0.9 if x1 - x0 < 60 else 0.1


def test_under_the_score_the_last_good_prompt_is_used(fish) -> None:
    frames, _ = fish
    key = np.zeros((160, 160), bool)
    key[70:90, 40:60] = True  # 20 px wide: grows 12 px a frame
    follower = Follower(GrowingSegmenter(), FollowSettings(min_score=0.5))
    chain = list(follower.chain(Video.open(frames), key, 0, 8))
    # Frames 1-4 score well (their prompts 20, 32, 44, 56 px wide); frame 5's prompt, from
    # frame 4's 68 px mask, scores 0.1, and the last good prompt (frame 4's, 56 px) 0.9; so
    # on, frame after frame.
    assert [f.fell_back for f in chain] == [False] * 4 + [True] * 3
    assert [f.score for f in chain] == [0.9] * 7
    assert chain[4].mask.any(axis=0).sum() == 68  # from the 56 px prompt, not the 68 px one


def test_interior_points_spread_inside_the_mask() -> None:
    mask = np.zeros((40, 60), bool)
    mask[10:30, 5:55] = True
    points = interior_points(mask, 6)
    assert points.shape == (6, 2) and mask[points[:, 1].astype(int), points[:, 0].astype(int)].all()
    assert np.ptp(points[:, 0]) > 25  # spread along the long side, not bunched at the centre


def test_bad_segmenter_files_are_one_line_errors(files, tmp_path: Path) -> None:
    encoder, decoder = files
    video = Video.open(samples.write_sample_video(tmp_path / "video"))
    first = samples.write_sample_masks(tmp_path / "masks") / "00000.png"
    with pytest.raises(InputError, match=r"needs both segmenter files: -O masker\.encoder"):
        SamMasker(SamMasker.Options(encoder=encoder, first=first)).masks(video)
    with pytest.raises(InputError, match=r"segmenter decoder .* does not exist"):
        SamMasker(
            SamMasker.Options(encoder=encoder, decoder=tmp_path / "no.onnx", first=first)
        ).masks(video)
    junk = tmp_path / "junk.onnx"
    junk.write_bytes(b"not a model")
    with pytest.raises(PluginError, match="is not an ONNX model"):
        OnnxSegmenter(junk, decoder)
    wrong = export_wrong_model(tmp_path / "wrong.onnx")  # (1, 3, 8, 8) -> (1, 3)
    with pytest.raises(PluginError, match=r"must return feature maps \(1, C, h, w\)"):
        OnnxSegmenter(wrong, decoder)
    with pytest.raises(PluginError, match="must take the encoder's 3 feature maps"):
        OnnxSegmenter(encoder, encoder)
    other = export_by_the_sam2_recipe(
        TinyImageEncoder(), TinyMaskDecoder(side=64), tmp_path / "small", side=64
    )
    with pytest.raises(PluginError, match="but the encoder returns"):
        OnnxSegmenter(encoder, other[1])


def test_an_empty_keyframe_says_the_object_is_gone_without_asking(files, fish, caplog) -> None:
    frames, masks = fish
    truth = truth_of(masks)
    keys = {0: truth[0], 10: np.zeros_like(truth[0])}  # from frame 10 the object is not there
    with caplog.at_level(logging.INFO, logger="dmt.maskers"):
        found = Follower(OnnxSegmenter(*files)).masks(Video.open(frames), keys, 0, 16)
    assert not found[6:].any() and found[:5].any(axis=(1, 2)).all()
    assert "scored" not in caplog.text  # nothing doubted: frames 6-15 were never segmented


def test_the_segmenters_answer_keeps_the_clicks_on_their_side(files, fish) -> None:
    """Whatever the segmenter answers, a click on the object is in the mask and one off it is
    not (here a + click on the water and a - click on the fish)."""
    from dmt_plugins.maskers.select import parse_selection, segmented_by_prompt

    frames, masks = fish
    image, truth = Video.open(frames).frame(0), truth_of(masks)[0]
    ys, xs = np.nonzero(truth)
    on_fish = int(xs[len(xs) // 2]), int(ys[len(ys) // 2])
    water = next((x, y) for x, y in ((5, 5), (150, 5), (5, 150), (150, 150)) if not truth[y, x])
    selection = parse_selection("0,0,159,159", f"-{on_fish[0]},{on_fish[1]} +{water[0]},{water[1]}")
    found = segmented_by_prompt(OnnxSegmenter(*files), image, selection, 0)
    assert found[water[1], water[0]] and not found[on_fish[1], on_fish[0]]
