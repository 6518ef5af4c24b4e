from __future__ import annotations

import pickle
from pathlib import Path

import numpy as np
import pytest

from dmt_core import FormatError, InputError, ShapeError, Tracks


def make_tracks(frames: int = 5, points: int = 3) -> Tracks:
    rng = np.random.default_rng(0)
    positions = rng.uniform(0, 50, (frames, points, 2)).astype(np.float32)
    visible = rng.uniform(size=(frames, points)) > 0.3
    return Tracks(positions, visible, 12.0, (64, 48))


def test_save_load_round_trip(tmp_path: Path) -> None:
    tracks = make_tracks()
    path = tracks.save(tmp_path / "t.npz")
    assert Tracks.load(path) == tracks
    with np.load(path, allow_pickle=False) as archive:
        assert sorted(archive.files) == [
            "first_frame",
            "fps",
            "frame_step",
            "size",
            "tracks",
            "visible",
        ]


def test_arrays_are_read_only_float32() -> None:
    tracks = Tracks(np.zeros((2, 1, 2), np.float64), np.ones((2, 1), bool), 5, (4, 4))
    assert tracks.positions.dtype == np.float32
    with pytest.raises(ValueError):
        tracks.positions[0, 0, 0] = 1


@pytest.mark.parametrize(
    ("positions", "visible", "message"),
    [
        (np.zeros((2, 3)), np.ones((2, 3), bool), r"expected shape \(T, N, 2\), got \(2, 3\)"),
        (np.zeros((2, 3, 3)), np.ones((2, 3), bool), "dimension 2 must be 2"),
        (np.zeros((2, 3, 2)), np.ones((2, 4), bool), "N must be 3"),
        (np.zeros((2, 3, 2)), np.ones((2, 3), np.int32), "dtype must be bool"),
        (np.zeros((2, 3, 2), np.int64), np.ones((2, 3), bool), "dtype must be floating"),
    ],
)
def test_bad_shapes_name_expected_and_actual(positions, visible, message) -> None:
    with pytest.raises(ShapeError, match=message):
        Tracks(positions, visible, 10, (8, 8))


def test_nan_where_visible_is_refused_but_allowed_where_hidden() -> None:
    positions = np.zeros((2, 2, 2), np.float32)
    positions[1, 0] = np.nan
    visible = np.ones((2, 2), bool)
    with pytest.raises(FormatError, match="frame 1, point 0"):
        Tracks(positions, visible, 10, (8, 8))
    visible[1, 0] = False
    assert Tracks(positions, visible, 10, (8, 8)).num_points == 2


@pytest.mark.parametrize(
    ("fps", "size"), [(0, (8, 8)), (float("nan"), (8, 8)), (5, (0, 8)), (5, (8,))]
)
def test_bad_fps_and_size(fps, size) -> None:
    with pytest.raises(FormatError):
        Tracks(np.zeros((1, 1, 2)), np.ones((1, 1), bool), fps, size)


def test_reads_tapvid_style_files(tmp_path: Path) -> None:
    points = np.arange(3 * 4 * 2, dtype=np.float32).reshape(3, 4, 2)  # (N, T, 2)
    occluded = np.zeros((3, 4), bool)
    occluded[1, 2] = True
    points[2, 3] = np.nan  # NaN where occluded is not flagged: treated as not visible
    path = tmp_path / "tapvid.npz"
    np.savez(path, points=points, occluded=occluded)
    with pytest.raises(FormatError, match="does not store fps and size"):
        Tracks.load(path)
    tracks = Tracks.load(path, fps=30, size=(100, 80))
    assert tracks.positions.shape == (4, 3, 2)
    np.testing.assert_array_equal(tracks.positions[:, 0], points[0])
    assert not tracks.visible[2, 1] and not tracks.visible[3, 2] and tracks.visible[0, 0]


def test_tapvid_sparse_frames_are_spread_out(tmp_path: Path) -> None:
    points = np.ones((2, 3, 2), np.float32)
    path = tmp_path / "sparse.npz"
    np.savez(
        path,
        points=points,
        occluded=np.zeros((2, 3), bool),
        frame_indices=[0, 5, 10],
        fps=24.0,
        size=[64, 64],
    )
    tracks = Tracks.load(path)
    assert tracks.num_frames == 11
    assert tracks.visible[[0, 5, 10]].all() and not tracks.visible[[1, 4, 9]].any()


def test_pickled_content_is_refused(tmp_path: Path) -> None:
    path = tmp_path / "evil.npz"
    np.savez(path, tracks=np.array([{"a": 1}], dtype=object), visible=np.ones((1, 1), bool))
    with pytest.raises(FormatError, match="never unpickles"):
        Tracks.load(path)


def test_a_pickle_file_is_not_an_npz(tmp_path: Path) -> None:
    path = tmp_path / "evil.npz"
    path.write_bytes(pickle.dumps({"tracks": 1}))
    with pytest.raises((InputError, FormatError)):
        Tracks.load(path)


def test_missing_file_and_wrong_keys(tmp_path: Path) -> None:
    with pytest.raises(InputError, match="does not exist"):
        Tracks.load(tmp_path / "nope.npz")
    path = tmp_path / "other.npz"
    np.savez(path, something=np.zeros(3))
    with pytest.raises(FormatError, match="expected 'tracks'"):
        Tracks.load(path)
    bad = tmp_path / "bad.npz"
    np.savez(bad, tracks=np.zeros((2, 3)), visible=np.ones((2, 3), bool), fps=1.0, size=[4, 4])
    with pytest.raises(FormatError, match=r"bad.npz.*expected shape"):
        Tracks.load(bad)
