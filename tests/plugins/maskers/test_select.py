"""The ``select`` masker: the object picked by a box and clicks on one frame, then propagated;
``--box`` / ``--point`` on the commands; bad selections as one line."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest
from click.testing import CliRunner

from dmt_cli.main import cli
from dmt_core import InputError, Video
from dmt_core.testing import MaskerContract, samples
from dmt_core.testing.maskers import region_j
from dmt_plugins.maskers.select import SelectingMasker, Selection, parse_selection, segment


@pytest.fixture(autouse=True)
def no_remembered_answers():
    """Each test segments for itself: the masker remembers answered selections per frame
    (:class:`select._Answers`), and tests here patch the segmentation."""
    import dmt_plugins.maskers.select as select

    select._ANSWERS.masks.clear()
    yield
    select._ANSWERS.masks.clear()


class TestSelectingMasker(MaskerContract):
    plugin = SelectingMasker
    distribution = "dmt-sketch"
    masks_are_per_frame = False  # propagated from the box's frame, the first of the range

    def make_options(self, tmp_path: Path) -> Any:
        # The square's box on frame 0 (12..27, 16..31) with a margin: it covers it on frame 2,
        # where the range of the contract's range check starts, too.
        return SelectingMasker.Options(box="6,10,38,38", points="+20,24")

    def test_follows_the_square_from_its_box(self, instance: Any, video: Video) -> None:
        found, truth = instance.masks(video), samples.sample_masks()
        assert min(region_j(f, t) for f, t in zip(found, truth, strict=True)) > 0.8


def test_parses_boxes_and_clicks() -> None:
    assert parse_selection("1,2,30,40@7", "+5,6 -7.5,8;+9,10") == Selection(
        (1.0, 2.0, 30.0, 40.0), 7, ((5.0, 6.0), (9.0, 10.0)), ((7.5, 8.0),)
    )
    for box, points, message in (
        ("", "", "needs the object's box"),
        ("1,2,3", "", "is not X0,Y0,X1,Y1"),
        ("5,5,5,9", "", "is empty"),
        ("1,2,30,40", "5,6", "is not \\+X,Y"),
    ):
        with pytest.raises(InputError, match=message):
            parse_selection(box, points)


def test_a_box_and_clicks_segment_the_object() -> None:
    """A textured square on a plain ground: its box alone finds it; a click off it at a corner
    of a too-large box keeps that corner out; the box's frame and the clicks are checked."""
    frame, truth = samples.sample_frames(1)[0], samples.sample_masks(1)[0]
    box = parse_selection("8,12,32,36", "")
    assert region_j(segment(frame, box), truth) > 0.9
    with pytest.raises(InputError, match="lies outside the 64x48 frame"):
        segment(frame, parse_selection("70,50,90,60", ""))
    with pytest.raises(InputError, match="click \\+80,5 lies outside"):
        segment(frame, parse_selection("8,12,32,36", "+80,5"))
    with pytest.raises(InputError, match="contradict each other"):
        segment(frame, parse_selection("8,12,32,36", "+20,24 -21,24"))


def test_box_and_point_choose_select_on_the_commands(tmp_path: Path) -> None:
    frames = samples.write_sample_video(tmp_path / "clip")
    out = tmp_path / "masks"
    result = CliRunner().invoke(
        cli, ["mask", str(frames), "--box", "6,10,38,38", "--point", "+20,24", "-o", str(out), "-q"]
    )
    assert result.exit_code == 0, result.output
    assert "(select)" in result.output and len(list(out.iterdir())) == 8
    both = CliRunner().invoke(
        cli,
        [
            "mask",
            str(frames),
            "--box",
            "6,10,38,38",
            "--masker",
            "tracks",
            "-o",
            str(tmp_path / "x"),
        ],
    )
    assert both.exit_code == 2 and "cannot be combined with --masker tracks" in both.output
    assert not (tmp_path / "x").exists()


def two_parts_frame() -> tuple[np.ndarray, np.ndarray]:
    """(48, 64, 3) a red square and, 6 px from it, a small red patch (6% of its area) on a
    noisy grey ground; (48, 64) bool the two."""
    rng = np.random.default_rng(0)
    frame = rng.normal(120, 8, (48, 64, 3)).clip(0, 255).astype(np.uint8)
    truth = np.zeros((48, 64), bool)
    truth[10:40, 8:38] = True
    truth[20:27, 44:51] = True
    frame[truth] = (200, 30, 30)
    return frame, truth


def test_a_click_keeps_a_separate_part_however_small() -> None:
    """A click on the object keeps the part it touches, however small or separate (the
    small-parts cleaning would drop it)."""
    frame, truth = two_parts_frame()
    alone = segment(frame, parse_selection("4,6,56,44", ""))
    assert not alone[23, 47], "the small patch is dropped without a click (else no test)"
    kept = segment(frame, parse_selection("4,6,56,44", "+47,23"))
    assert kept[20:27, 44:51].all() and region_j(kept, truth) > 0.9


def test_a_click_off_the_object_takes_the_part_it_is_on_out() -> None:
    """A dull red tab on the red square is in the box's mask; a click on it takes the whole tab
    out (its colour region, not just a disc) and leaves the square."""
    frame, _ = two_parts_frame()
    frame[18:30, 38:50] = (180, 50, 50)  # near the red: a disc alone does not take it
    alone = segment(frame, parse_selection("4,6,56,44", ""))
    assert alone[18:30, 40:50].mean() > 0.8, "the tab is in the box's mask (else no test)"
    cut = segment(frame, parse_selection("4,6,56,44", "-45,24"))
    assert not cut[24, 45] and cut[18:30, 40:50].mean() < 0.1
    assert cut[10:40, 8:38].mean() > 0.95


def test_the_clicked_pixels_stay_on_their_side_through_the_masker(tmp_path: Path) -> None:
    import cv2

    frame, _ = two_parts_frame()
    folder = tmp_path / "frames"
    folder.mkdir()
    for index in range(3):
        cv2.imwrite(str(folder / f"{index:03d}.png"), cv2.cvtColor(frame, cv2.COLOR_RGB2BGR))
    masker = SelectingMasker(SelectingMasker.Options(box="4,6,56,44", points="+47,23 -22,25"))
    masks = masker.masks(Video.open(folder))
    assert masks[0, 23, 47] and not masks[0, 25, 22]


def test_a_clicks_region_fills_its_part_and_stops_at_its_outline() -> None:
    from dmt_plugins.maskers.click_regions import click_regions

    image = np.zeros((20, 40, 3), np.uint8)
    image[:, 20:] = 255  # a black part and a white one
    on, off = click_regions(image, [(5.0, 10.0)], [(35.0, 10.0)], reach=30)
    assert on[:, :20].all() and not on[:, 20:].any()
    assert off[:, 20:].all() and not off[:, :20].any()
    near, _ = click_regions(image, [(5.0, 10.0)], [], reach=3)
    assert near[10, 5] and near.sum() == 25  # a 4-neighbour ball of 3 px: 2 r^2 + 2 r + 1


def test_clicks_that_make_grabcut_lose_the_object_keep_the_boxs_mask(monkeypatch) -> None:
    """Where GrabCut, relearning its colours from the clicks' regions, loses most of what the
    box alone found (here: it answers one corner pixel), the box's mask is kept, less what the
    clicks take off and plus what they add."""
    import dmt_plugins.maskers.select as select

    frame, truth = two_parts_frame()
    corner = np.zeros_like(truth)
    corner[0, 0] = True
    real = select._grabcut
    monkeypatch.setattr(
        select,
        "_grabcut",
        lambda image, box, on=None, off=None: real(image, box) if on is None else corner,
    )
    found = segment(frame, parse_selection("4,6,56,44", "-22,25 +47,23"))
    assert not found[0, 0] and not found[25, 22] and found[23, 47]
    assert found[11, 9] and found[38, 36]  # the square's corners, out of the cut's reach


def test_a_click_changes_only_what_touches_it(monkeypatch, tmp_path: Path) -> None:
    """Segmenting again with a click relearns GrabCut's colours for the whole frame; here it
    also answers a far blob (a stand-in for the background parts that share the clicked
    part's colours). Answered click by click, the mask takes the change the click touches
    (the small patch) and not the far one; all at once (``segment``) takes both."""
    import cv2

    import dmt_plugins.maskers.select as select

    frame, truth = two_parts_frame()
    far = np.zeros_like(truth)
    far[41:44, 4:56] = True  # over a tenth of the square: not cleaned away as a small part
    real = select._grabcut
    monkeypatch.setattr(
        select,
        "_grabcut",
        lambda image, box, on=None, off=None: (
            real(image, box, on, off) | (far if on is not None and on.any() else False)
        ),
    )
    at_once = segment(frame, parse_selection("4,6,56,44", "+47,23"))
    assert at_once[far].all(), "segmenting again takes the far blob (else no test)"
    folder = tmp_path / "frames"
    folder.mkdir()
    cv2.imwrite(str(folder / "000.png"), cv2.cvtColor(frame, cv2.COLOR_RGB2BGR))
    masker = SelectingMasker(SelectingMasker.Options(box="4,6,56,44", points="+47,23"))
    found = masker.masks(Video.open(folder))[0]
    assert found[20:27, 44:51].all() and not found[far].any()
    assert region_j(found, truth) > 0.9


def test_clicks_are_answered_in_the_order_given() -> None:
    from dmt_plugins.maskers.select import selections_click_by_click

    steps = selections_click_by_click("4,6,56,44", "-22,25 +47,23;-30,30")
    assert [(len(s.on), len(s.off)) for s in steps] == [(0, 0), (0, 1), (1, 1), (1, 2)]
    assert steps[-1] == parse_selection("4,6,56,44", "-22,25 +47,23 -30,30")


def test_a_click_added_to_the_last_ones_costs_one_segmentation(monkeypatch) -> None:
    """The studio sends the clicks so far with each new one: the answers to the earlier ones
    are remembered (per frame), so the new click segments once, and the mask is the same as
    answering all of them cold."""
    import dmt_plugins.maskers.select as select
    from dmt_plugins.maskers.select import segment_click_by_click, selections_click_by_click

    frame, _ = two_parts_frame()
    box, clicks = "4,6,56,44", ["+47,23", "-22,25", "+30,30"]
    cold = segment_click_by_click(frame, selections_click_by_click(box, " ".join(clicks)))
    select._ANSWERS.masks.clear()  # forget them: answer one click at a time
    calls = []
    real = select._segmented
    monkeypatch.setattr(select, "_segmented", lambda image, s: calls.append(s) or real(image, s))
    for count in range(1, len(clicks) + 1):
        calls.clear()
        found = segment_click_by_click(
            frame, selections_click_by_click(box, " ".join(clicks[:count]))
        )
        assert len(calls) == (2 if count == 1 else 1)  # the box's mask once, then one a click
    np.testing.assert_array_equal(found, cold)
    other = frame.copy()
    other[0, 0] = 0  # another frame: nothing remembered applies
    calls.clear()
    segment_click_by_click(other, selections_click_by_click(box, clicks[0]))
    assert len(calls) == 2
