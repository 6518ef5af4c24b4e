"""``dmt track`` end to end on the sample clip."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest
from click.testing import CliRunner

from dmt_cli.main import cli
from dmt_core import Tracks
from dmt_core.testing import samples
from tests.plugins.trackers.test_trackers import corner_queries


@pytest.fixture
def frames(tmp_path: Path) -> Path:
    return samples.write_sample_video(tmp_path / "frames")


def run(*args: object):
    return CliRunner().invoke(cli, ["track", *map(str, args)])


def test_tracks_queries_from_csv_and_npz_and_writes_a_preview(frames: Path, tmp_path: Path) -> None:
    csv_file = tmp_path / "q.csv"
    csv_file.write_text("t,x,y\n" + "\n".join(",".join(map(str, row)) for row in corner_queries(0)))
    npz_file = tmp_path / "q.npz"
    np.savez(npz_file, queries=corner_queries(0))
    for queries in (csv_file, npz_file):
        out = tmp_path / f"tracks-{queries.suffix[1:]}.npz"
        preview = tmp_path / f"preview-{queries.suffix[1:]}.mp4"
        result = run(
            frames, "--fps", 8, "--queries", queries, "-o", out, "--preview", preview, "-q"
        )
        assert result.exit_code == 0, result.output
        assert "4 points x 8 frames" in result.output
        tracks = Tracks.load(out)
        assert tracks.fps == 8 and tracks.size == samples.SAMPLE_SIZE
        assert np.linalg.norm(tracks.positions - samples.square_corners(), axis=-1).max() < 0.75
        capture = cv2.VideoCapture(str(preview))
        assert int(capture.get(cv2.CAP_PROP_FRAME_COUNT)) == 8
        assert (preview.stat().st_mode & 0o777) != 0o600


def test_masks_restrict_sampling_and_plugins_are_selectable(frames: Path, tmp_path: Path) -> None:
    masks = samples.write_sample_masks(tmp_path / "masks")
    out = tmp_path / "t.npz"
    result = run(
        frames, "--tracker", "flow", "-O", "tracker.points=30", "--masks", masks, "-o", out, "-q"
    )
    assert result.exit_code == 0, result.output
    tracks = Tracks.load(out)
    assert tracks.num_points == 30


@pytest.mark.parametrize(
    ("args", "code", "message"),
    [
        (["--tracker", "cotracker"], 2, "unknown tracker 'cotracker'"),
        (["-O", "tracker.window=2"], 2, "must be >= 5"),
        (["--queries", "missing.csv"], 1, "does not exist"),
        (["--masks", "nowhere"], 1, "does not exist"),
    ],
)
def test_errors(frames: Path, tmp_path: Path, args: list[str], code: int, message: str) -> None:
    result = CliRunner().invoke(cli, ["track", str(frames), "-o", str(tmp_path / "t.npz"), *args])
    assert result.exit_code == code, result.output
    assert message in result.output
    assert "Traceback" not in result.output
    assert not (tmp_path / "t.npz").exists()


def test_refuses_to_overwrite(frames: Path, tmp_path: Path) -> None:
    out = tmp_path / "t.npz"
    out.write_text("keep")
    result = run(frames, "-o", out, "-q")
    assert result.exit_code == 1 and "already exists" in result.output
    assert out.read_text() == "keep"


def test_bad_queries_files(frames: Path, tmp_path: Path) -> None:
    bad = tmp_path / "bad.csv"
    bad.write_text("t,x\n0,1\n")
    result = run(frames, "--queries", bad, "-o", tmp_path / "t.npz")
    assert result.exit_code == 1 and "must hold rows t,x,y" in result.output
