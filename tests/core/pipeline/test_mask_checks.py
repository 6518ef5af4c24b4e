"""Masks that say when they fail: every frame's mask against the clip's, notes naming frames."""

from __future__ import annotations

import json
import re
from pathlib import Path

import cv2
import numpy as np
import pytest
from click.testing import CliRunner

from dmt_cli.main import cli
from dmt_core import Video
from dmt_core.pipeline.canvas.mask_checks import (
    MaskProblem,
    frame_runs,
    mask_problems,
    track_support,
)
from dmt_core.testing import samples


def squares(sides: list[int], size: int = 48) -> np.ndarray:
    """(T, size, size) masks: a centred square of each side (0: empty)."""
    masks = np.zeros((len(sides), size, size), bool)
    for t, side in enumerate(sides):
        start = (size - side) // 2
        masks[t, start : start + side, start : start + side] = side > 0
    return masks


def test_frame_runs() -> None:
    assert frame_runs((3, 4, 5, 9)) == "3-5, 9" and frame_runs([7]) == "7"


def test_a_mask_that_shrinks_onto_a_part_is_named_by_its_frames() -> None:
    masks = squares([20] * 10 + [6] * 5 + [20] * 5)
    assert mask_problems(masks, first_frame=5) == [MaskProblem("shrink", tuple(range(15, 20)))]
    message = mask_problems(masks, 5)[0].message()
    assert message.startswith("masks shrink to under 0.5x the area around them in frames 15-19:")
    assert "--masks DIR" in message and "dmt mask --preview" in message


def test_gradual_change_is_fine_and_sudden_or_missing_masks_are_not() -> None:
    assert mask_problems(squares(list(range(14, 21)))) == []  # approaching: 196 -> 400 px
    assert mask_problems(squares([8] * 5 + [12] * 5)) == [MaskProblem("jump", (5,))]
    assert mask_problems(squares([10, 10, 0, 0, 10, 30])) == [
        MaskProblem("empty", (2, 3)),
        MaskProblem("grow", (5,)),
    ]
    assert mask_problems(squares([0, 0])) == [] and mask_problems(squares([10])) == []


def test_sizes_are_judged_against_the_frames_around_and_the_users_frames() -> None:
    """A zoom over two seconds is no failure; where most frames are wrong, the user's frame
    (not the clip's median) says which."""
    zoom = [round(10 * 1.02**t) for t in range(60)]  # 10 -> 32 px: 10x the area
    assert mask_problems(squares(zoom, size=40)) == []
    wrong_most = squares([20] * 4 + [8] * 16)  # frames 4-19 lost the object
    assert mask_problems(wrong_most) == [MaskProblem("grow", (0, 1, 2, 3))]  # the good ones
    assert mask_problems(wrong_most, trusted=(0,)) == [MaskProblem("shrink", tuple(range(4, 13)))]


def test_tracks_that_leave_the_masks_say_the_masks_lost_the_object() -> None:
    """The masks keep their size but stay where the object was; its tracks move on. Points
    that never touch the masks (a tracker may seed anywhere) do not count."""
    masks = np.zeros((6, 64, 96), bool)
    masks[:, 10:30, 10:30] = True  # stale: the object moves right 8 px a frame
    grid = np.stack(np.meshgrid(np.arange(12, 28, 2.0), np.arange(12, 28, 2.0)), -1)
    on_object = grid.reshape(-1, 2)
    elsewhere = on_object + np.array([0, 30])  # on the background, below the masks
    moved = [on_object + np.array([8 * t, 0]) for t in range(6)]
    positions = np.stack([np.concatenate([points, elsewhere]) for points in moved])
    visible = np.ones(positions.shape[:2], bool)
    support = track_support(masks, positions, visible)
    assert support[0] == 1.0 and np.all(np.diff(support) <= 0) and support[-1] == 0.0
    assert np.isnan(track_support(masks, positions, visible & False)).all()  # too few to judge
    following = masks.copy()
    for t in range(6):
        following[t] = np.roll(masks[t], 8 * t, axis=1)
    np.testing.assert_array_equal(track_support(following, positions, visible), np.ones(6))


def test_dmt_track_warns_where_the_masks_lose_the_tracks(tmp_path: Path) -> None:
    frames, truth = samples.write_demo_clip(tmp_path / "clip", frames=12, size=96)
    stale = tmp_path / "stale"
    stale.mkdir()
    first = cv2.imread(str(sorted(truth.iterdir())[0]), cv2.IMREAD_GRAYSCALE)
    for path in sorted(truth.iterdir()):
        cv2.imwrite(str(stale / path.name), first)  # the masks stop following the fish
    for masks, warned in ((stale, True), (truth, False)):
        result = CliRunner().invoke(
            cli,
            [
                "track",
                str(frames),
                "--masks",
                str(masks),
                "-o",
                str(tmp_path / f"{masks.name}.npz"),
                "-q",
            ],
        )
        assert result.exit_code == 0, result.output
        said = "warning: masks lost the object in frames"
        assert (said in result.output) == warned, result.output
        assert not warned or re.search(said + r" 3-11 \(they hold under 50% of the", result.output)


def test_points_followed_from_the_first_frame_leave_a_stale_mask_and_stay_on_a_true_one(
    tmp_path: Path,
) -> None:
    """The object's points, seeded on the user's frame and never re-seeded, stay on masks that
    follow it and leave masks that stay where it was; a mask given for the frames before the
    user's frame is judged by points followed back from it."""
    from dmt_core.pipeline.canvas.mask_checks import followed_support, lost_problems

    frames, truth = samples.write_demo_clip(tmp_path / "clip", frames=12, size=96)
    video = Video.open(frames, fps=8)
    masks = np.stack(
        [cv2.imread(str(p), cv2.IMREAD_GRAYSCALE) > 127 for p in sorted(truth.iterdir())]
    )
    np.testing.assert_array_equal(followed_support(video, masks), np.ones(12))
    assert lost_problems(video, masks) == []
    stale = np.repeat(masks[:1], 12, axis=0)
    support = followed_support(video, stale)
    assert support[0] == 1.0 and support[-1] == 0.0 and np.all(np.diff(support) <= 0)
    assert lost_problems(video, stale) == [MaskProblem("lost", tuple(range(3, 12)))]
    late = np.repeat(masks[-1:], 12, axis=0)  # right on frame 11 only, the user's frame
    (back,) = lost_problems(video, late, trusted=(11,))
    assert back.frames == tuple(range(len(back.frames))) and 3 <= len(back.frames) <= 9
    assert lost_problems(video, masks[4:], first_frame=4, trusted=(4,)) == []


def test_dmt_mask_warns_chooses_a_masker_and_previews(tmp_path: Path) -> None:
    frames, truth = samples.write_demo_clip(tmp_path / "clip", frames=8, size=64)
    shrinking = tmp_path / "shrinking"
    shrinking.mkdir()
    for t, path in enumerate(sorted(truth.iterdir())):
        mask = cv2.imread(str(path), cv2.IMREAD_GRAYSCALE)
        if t >= 5:  # the last three frames' masks lose most of the fish
            mask = cv2.erode(mask, np.ones((9, 9), np.uint8))
        cv2.imwrite(str(shrinking / path.name), mask)
    result = CliRunner().invoke(
        cli, ["mask", str(frames), "--masks", str(shrinking), "-o", str(tmp_path / "m"), "-q"]
    )
    assert result.exit_code == 0, result.output
    assert "warning: masks shrink to under 0.5x the area around them in frames 5-7" in result.output
    # the flagged run's middle, then the frame farthest from it and from frame 0
    assert "correct first: frames 6, 3\n" in result.output
    preview = tmp_path / "masks.mp4"
    chosen = CliRunner().invoke(
        cli, ["mask", str(frames), "-o", str(tmp_path / "auto"), "--preview", str(preview), "-q"]
    )
    assert chosen.exit_code == 0, chosen.output
    assert "masks (auto)" in chosen.output and len(list((tmp_path / "auto").iterdir())) == 8
    video = cv2.VideoCapture(str(preview))
    assert int(video.get(cv2.CAP_PROP_FRAME_COUNT)) == 8


def test_the_report_marks_the_frames_the_checks_flag() -> None:
    from dmt_core.evaluation.report import flagged_frames, mask_overview

    masks = squares([20] * 10 + [6] * 5 + [20] * 5)
    frames = np.full((20, 48, 48, 3), 128, np.uint8)
    ink = np.ones((20, 48, 48))
    indices = list(range(100, 120))
    flagged = flagged_frames(None, masks, indices)  # a run recorded before masks.problems
    assert flagged == set(range(10, 15))
    page = mask_overview(frames, masks, ink, indices, flagged)
    assert page.count('class="flagged"') == 5  # frames 10-14 on the coverage chart
    assert page.count('class="thumb flagged"') == 2 and "frame 119" in page  # strip: 8 frames


def test_a_run_on_masks_wrong_in_most_frames_stops_before_optimising(tmp_path: Path) -> None:
    """Five of eight masks empty: one line naming them, nothing written; --accept-masks goes on
    and run.json keeps what the checks found."""
    frames, truth = samples.write_demo_clip(tmp_path / "clip", frames=8, size=64)
    gappy = tmp_path / "gappy"
    gappy.mkdir()
    for t, path in enumerate(sorted(truth.iterdir())):
        mask = cv2.imread(str(path), cv2.IMREAD_GRAYSCALE)
        cv2.imwrite(str(gappy / path.name), mask * (t in (0, 4, 7)))
    out = tmp_path / "run"
    args = [
        "run",
        str(frames),
        "--masks",
        str(gappy),
        "-o",
        str(out),
        "--iterations",
        "2",
        "--strokes",
        "4",
        "--size",
        "64",
        "-q",
    ]
    refused = CliRunner().invoke(cli, args)
    assert refused.exit_code != 0 and not out.exists(), refused.output
    said = refused.output.strip().splitlines()[-1]
    assert "the masks look wrong in 5 of 8 frames (empty: frames 1-3, 5-6)" in said
    assert "--accept-masks" in said and "Traceback" not in refused.output
    accepted = CliRunner().invoke(cli, [*args, "--accept-masks"])
    assert accepted.exit_code == 0, accepted.output
    record = json.loads((out / "run.json").read_text())
    assert {"kind": "empty", "frames": [1, 2, 3, 5, 6]} in record["masks"]["problems"]


def test_keyframe_maskers_trust_the_users_frames(tmp_path: Path) -> None:
    from dmt_core import get_plugin
    from dmt_core.data.frames import FrameRange
    from dmt_core.data.video import Video

    frames, truth = samples.write_demo_clip(tmp_path / "clip", frames=8, size=64)
    keys = tmp_path / "keys"
    keys.mkdir()
    for name in ("00000.png", "00005.png"):
        (keys / name).write_bytes((truth / name).read_bytes())
    video = Video.open(frames, fps=8)
    propagate = get_plugin("masker", "propagate", folder=str(keys))
    assert propagate.trusted_frames(video) == (0, 5)
    assert propagate.trusted_frames(video, FrameRange(1, 8)) == (5,)
    select = get_plugin("masker", "select", box="10,10,40,40@3")
    assert select.trusted_frames(video) == (3,)
    assert get_plugin("masker", "files", folder=str(truth)).trusted_frames(video) == ()


def test_a_run_stops_where_the_checks_flag_over_a_quarter_of_its_frames() -> None:
    """Over BLIND_SHARE of the frames flagged, by any check, stop a run; --accept-masks goes on."""
    from dmt_core.errors import InputError
    from dmt_core.pipeline.canvas.prepare import refuse_blind

    refuse_blind([MaskProblem("lost", (7, 8))], 0, 10, accept=False)  # a few frames: a warning
    with pytest.raises(InputError, match=r"look wrong in 3 of 10 frames \(lost: frames 7-9\)"):
        refuse_blind([MaskProblem("lost", (7, 8, 9))], 0, 10, accept=False)
    refuse_blind([MaskProblem("lost", (7, 8, 9))], 0, 10, accept=True)
    with pytest.raises(InputError, match=r"3 of 10 frames \(empty, lost: frames 1, 8-9\)"):
        refuse_blind([MaskProblem("empty", (1,)), MaskProblem("lost", (8, 9))], 0, 10, False)


def test_the_frames_to_correct_first_are_the_middles_of_the_longest_flagged_stretches() -> None:
    from dmt_core.pipeline.canvas.mask_checks import frames_to_correct

    lost = MaskProblem("lost", tuple(range(21, 50)))
    assert frames_to_correct([lost], 0, 50, (0,), count=1) == (35,)
    shrunk = MaskProblem("shrink", (3, 4, 5))
    assert frames_to_correct([shrunk, lost], 0, 50, (0,)) == (35, 4)
    gappy = MaskProblem("lost", (23, 24, 25, 27, 28, 30, 31, 39))  # 23-31 is one stretch
    assert frames_to_correct([gappy], 0, 40, (0,)) == (27, 39)
    assert frames_to_correct([], 0, 50, (0,)) == (24, 36)  # halving what no one gave
    assert frames_to_correct([], 100, 3, (100, 101, 102)) == ()  # every frame given


def test_a_small_fast_spinning_ball_hidden_behind_a_tree_is_not_flagged(tmp_path: Path) -> None:
    """Its true masks shrink behind the trunk and its surface slides under its outline: the
    points followed from frame 0 stay on what is seen of it and are dropped where it is
    hidden, so neither the shrink nor the spin is a warning; masks left where it started are."""
    from dmt_core.pipeline.canvas.mask_checks import problems_of

    frames, truth = samples.write_rolling_ball_clip(tmp_path / "ball")
    result = CliRunner().invoke(
        cli, ["mask", str(frames), "--masks", str(truth), "-o", str(tmp_path / "m")]
    )
    assert result.exit_code == 0 and "warning" not in result.output, result.output
    video = Video.open(frames, fps=24)
    masks = np.stack(
        [cv2.imread(str(p), cv2.IMREAD_GRAYSCALE) > 127 for p in sorted(truth.iterdir())]
    )
    assert mask_problems(masks) != []  # by size alone, the hidden frames look shrunk
    stale = np.repeat(masks[:1], len(masks), axis=0)
    (lost,) = problems_of(stale, 0, video)
    assert lost.kind == "lost" and lost.frames[0] <= 5 and len(lost.frames) >= 8


def test_points_leaving_the_frame_are_dropped_on_its_last_pixel(tmp_path: Path) -> None:
    """A textured square slides out of the frame to the right: every point still followed
    lies on a pixel of the frame (rounded), and the points go as the square does."""
    from dmt_core.pipeline.canvas.mask_checks import followed_points

    rng = np.random.default_rng(0)
    texture = cv2.GaussianBlur(rng.integers(0, 255, (24, 24, 3), dtype=np.uint8), (3, 3), 0)
    folder = tmp_path / "frames"
    folder.mkdir()
    for t in range(8):
        image = np.full((64, 96, 3), 200, np.uint8)
        x = 60 + 5 * t
        image[20:44, x : min(96, x + 24)] = texture[:, : max(0, min(24, 96 - x))]
        cv2.imwrite(str(folder / f"{t:05d}.png"), image)
    mask = np.zeros((64, 96), bool)
    mask[20:44, 60:84] = True
    positions, visible = followed_points(Video.open(folder, fps=8), mask, 0, 8)
    pixels = np.rint(positions[visible])
    assert ((pixels >= 0) & (pixels <= (95, 63))).all()
    assert visible[0].sum() > 8 and visible[-1].sum() < visible[0].sum() / 2
