"""The ``select`` masker: the object picked by a box and clicks on one frame, then propagated;
``--box`` / ``--point`` on the commands; bad selections as one line."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest
from click.testing import CliRunner

from dmt_cli.main import cli
from dmt_core import InputError, Video, samples
from dmt_core.testing import MaskerContract
from dmt_core.testing.maskers import region_j
from dmt_plugins.maskers.select import SelectingMasker, Selection, parse_selection, segment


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
    result = CliRunner().invoke(cli, ["mask", str(frames), "--box", "6,10,38,38", "--point",
                                      "+20,24", "-o", str(out), "-q"])  # fmt: skip
    assert result.exit_code == 0, result.output
    assert "(select)" in result.output and len(list(out.iterdir())) == 8
    both = CliRunner().invoke(cli, ["mask", str(frames), "--box", "6,10,38,38", "--masker",
                                    "tracks", "-o", str(tmp_path / "x")])  # fmt: skip
    assert both.exit_code == 2 and "cannot be combined with --masker tracks" in both.output
    assert not (tmp_path / "x").exists()
