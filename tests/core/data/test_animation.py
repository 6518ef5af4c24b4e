from __future__ import annotations

import io
import json
import zipfile
from pathlib import Path

import numpy as np
import pytest

from dmt_core import FormatError, InputError, ShapeError, SketchAnimation
from dmt_core.data.animation import FORMAT_VERSION
from dmt_core.testing import samples


def test_round_trip_is_exact(tmp_path: Path) -> None:
    animation = SketchAnimation(
        np.random.default_rng(0).normal(size=(2, 7, 5, 2)),  # float64, two segments
        np.ones((3, 2)),
        (100, 80),
        2.5,
        6,
        metadata={"seed": 3, "plugins": ["a"]},
    )
    loaded = SketchAnimation.load(animation.save(tmp_path / "a.dmt"))
    assert loaded == animation and loaded.coefficients.dtype == np.float64


def test_saving_twice_gives_identical_bytes(tmp_path: Path) -> None:
    animation = samples.sample_animation()
    a, b = animation.save(tmp_path / "a.dmt"), animation.save(tmp_path / "b.dmt")
    assert a.read_bytes() == b.read_bytes()


def test_control_points_follow_the_bernstein_endpoints() -> None:
    animation = samples.sample_animation(degree=5)
    points = animation.control_points(np.array([0.0, 1.0]))
    assert points.shape == (2, animation.num_strokes, 4, 2)
    np.testing.assert_allclose(points[0], animation.coefficients[:, :, 0], atol=1e-5)
    np.testing.assert_allclose(points[1], animation.coefficients[:, :, -1], atol=1e-5)


def test_frame_times_and_widths() -> None:
    animation = samples.sample_animation(duration=1.0, fps=8)
    assert animation.num_frames_at(24) == 24
    times = animation.frame_times(24)
    assert times[0] == 0 and times[-1] == 1 and len(times) == 24
    widths = animation.widths_at(np.array([0.0, 0.5, 1.0]))
    np.testing.assert_allclose(widths[:, 0], [1.5, 2.0, 2.5], atol=1e-6)


@pytest.mark.parametrize(
    ("kwargs", "error", "message"),
    [
        ({"coefficients": np.zeros((2, 4, 3))}, ShapeError, r"\(S, P, n\+1, 2\)"),
        ({"coefficients": np.zeros((2, 5, 3, 2))}, ShapeError, "3k"),
        ({"widths": np.ones((3, 4))}, ShapeError, "S must be 2"),
        ({"widths": -np.ones((3, 2))}, FormatError, ">= 0"),
        ({"canvas_size": (0, 10)}, FormatError, "canvas_size"),
        ({"duration": 0}, FormatError, "duration"),
        ({"fps": -1}, FormatError, "fps"),
        ({"basis": "chebyshev"}, Exception, "unknown trajectory basis"),
        ({"metadata": {"x": object()}}, FormatError, "JSON"),
    ],
)
def test_validation(kwargs, error, message) -> None:
    args = {
        "coefficients": np.zeros((2, 4, 3, 2)),
        "widths": np.ones((3, 2)),
        "canvas_size": (10, 10),
        "duration": 1.0,
        "fps": 10.0,
    }
    args.update(kwargs)
    with pytest.raises(error, match=message):
        SketchAnimation(**args)


def _rewrite_header(path: Path, change) -> None:
    with zipfile.ZipFile(path) as archive:
        members = {name: archive.read(name) for name in archive.namelist()}
    header = json.loads(members["header.json"])
    change(header)
    members["header.json"] = json.dumps(header).encode()
    with zipfile.ZipFile(path, "w") as archive:
        for name, data in members.items():
            archive.writestr(name, data)


def test_newer_format_version_is_refused(tmp_path: Path) -> None:
    path = samples.sample_animation().save(tmp_path / "a.dmt")
    _rewrite_header(path, lambda h: h.update(format_version=FORMAT_VERSION + 1))
    with pytest.raises(FormatError, match="upgrade dmt-sketch"):
        SketchAnimation.load(path)


def test_damaged_files(tmp_path: Path) -> None:
    with pytest.raises(InputError, match="does not exist"):
        SketchAnimation.load(tmp_path / "none.dmt")
    text = tmp_path / "text.dmt"
    text.write_text("hello")
    with pytest.raises(InputError, match="not a zip"):
        SketchAnimation.load(text)
    partial = tmp_path / "partial.dmt"
    with zipfile.ZipFile(partial, "w") as archive:
        archive.writestr("header.json", "{}")
    with pytest.raises(FormatError, match=r"lacks coefficients\.npy"):
        SketchAnimation.load(partial)
    pickled = samples.sample_animation().save(tmp_path / "p.dmt")
    with zipfile.ZipFile(pickled) as archive:
        members = {name: archive.read(name) for name in archive.namelist()}
    buffer = io.BytesIO()
    np.save(buffer, np.array([{"a": 1}], dtype=object), allow_pickle=True)
    members["coefficients.npy"] = buffer.getvalue()
    with zipfile.ZipFile(pickled, "w") as archive:
        for name, data in members.items():
            archive.writestr(name, data)
    with pytest.raises(FormatError, match="damaged"):
        SketchAnimation.load(pickled)
