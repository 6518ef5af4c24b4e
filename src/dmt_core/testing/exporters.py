"""The exporter contract: files written atomically, read back by the kit's readers at two rates."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest

from dmt_core.data.animation import SketchAnimation
from dmt_core.testing import samples
from dmt_core.testing.base import PluginContract
from dmt_core.testing.readers import ReadBack, read_known


class ExporterContract(PluginContract):
    """Checks for ``exporter`` plugins: output written, atomic, deterministic, and read back:
    its frames, canvas and duration at two frame rates, and where it draws the first frame.

    Reading back uses :meth:`read_back`; by default the kit's reader for the formats it knows
    (:mod:`dmt_core.testing.readers`). A reader is part of the exporter contract: for another
    format, override it (``test_can_be_read_back`` fails, and says so, until it exists), so
    that the frame count, rate, canvas and placement of what the exporter writes are checked.
    """

    plugin_type = "exporter"
    export_fps: float = 12.0
    #: How far (px) control points read back may be from the animation's: writers round to
    #: 0.01 px and fit keyframes within 0.25 px; a half-pixel convention slip is 0.5 px.
    point_tolerance: float = 0.3
    #: How far (px) a raster first frame's ink centre may be from the strokes' (their curves
    #: sampled by arc length): round caps and antialiasing move it by a fraction of a pixel; a
    #: flipped or transposed picture moves it by many.
    ink_tolerance: float = 1.0

    def make_animation(self) -> SketchAnimation:
        return samples.sample_animation()

    def read_back(self, path: Path) -> ReadBack | None:
        """Parse the output at ``path`` (default: :func:`~dmt_core.testing.readers.read_known`;
        ``None`` for a format the kit does not know)."""
        return read_known(path)

    def expected_canvas_size(self, animation: SketchAnimation) -> tuple[int, int]:
        """(W, H) the output should declare: the animation's canvas; an exporter that draws in
        another frame (``overlay``: the video's) overrides this."""
        return animation.canvas_size

    def _export(self, instance: Any, folder: Path, name: str = "out", fps: float = 0) -> Path:
        folder.mkdir(parents=True, exist_ok=True)
        path = folder / f"{name}{instance.suffix}"
        instance.export(self.make_animation(), path, fps or self.export_fps)
        return path

    def _read(self, path: Path) -> ReadBack:
        parsed = self.read_back(path)
        assert parsed is not None, (
            f"the kit has no reader for this exporter's output ({path.suffix or 'a folder'}); "
            "a reader is part of the exporter contract: override read_back() to return a "
            "ReadBack of it (docs/reference.md)"
        )
        return parsed

    def test_declares_a_suffix(self) -> None:
        """``suffix`` is ``''`` (the output is a folder) or starts with a dot."""
        suffix = self.plugin.suffix
        assert isinstance(suffix, str) and (suffix == "" or suffix.startswith(".")), (
            f"suffix must be '' (a folder) or start with '.', got {suffix!r}"
        )

    def test_writes_the_output(self, instance: Any, tmp_path: Path) -> None:
        """Exporting writes a non-empty file (or folder) at the path given."""
        path = self._export(instance, tmp_path / "a")
        assert path.exists(), f"nothing written at {path}"
        if path.is_file():
            assert path.stat().st_size > 0, "empty output file"
        else:
            assert any(path.iterdir()), "empty output folder"

    def test_leaves_no_temporary_files(self, instance: Any, tmp_path: Path) -> None:
        """Nothing but the output is left in its folder."""
        path = self._export(instance, tmp_path / "a")
        assert sorted(p.name for p in path.parent.iterdir()) == [path.name]

    def test_replaces_an_existing_output(self, instance: Any, tmp_path: Path) -> None:
        """Exporting again replaces the output with the same bytes and leaves nothing else."""
        first = self._export(instance, tmp_path / "a")
        before = _snapshot(first)
        second = self._export(instance, tmp_path / "a")
        assert second == first and _snapshot(second) == before
        assert sorted(p.name for p in first.parent.iterdir()) == [first.name]

    def test_refuses_to_overwrite_without_force(self, instance: Any, tmp_path: Path) -> None:
        """Through the core's export (as the CLI calls it), an existing output is kept."""
        from dmt_core.errors import OutputExistsError
        from dmt_core.pipeline.output.export import export_animation

        path = self._export(instance, tmp_path / "a")
        before = _snapshot(path)
        with pytest.raises(OutputExistsError):
            export_animation(self.make_animation(), [instance], [path], fps=self.export_fps)
        assert _snapshot(path) == before
        export_animation(self.make_animation(), [instance], [path], fps=self.export_fps, force=True)
        assert path.exists()

    def test_is_deterministic(self, instance: Any, tmp_path: Path) -> None:
        """The same animation, exported twice, gives the same bytes."""
        first = self._export(instance, tmp_path / "a")
        second = self._export(instance, tmp_path / "b")
        assert _snapshot(first) == _snapshot(second), "same input gave different bytes"

    def test_can_be_read_back(self, instance: Any, tmp_path: Path) -> None:
        """The output can be read back (the kit's reader or the test class's ``read_back``),
        and says at least how many frames it has, its canvas or its duration."""
        parsed = self._read(self._export(instance, tmp_path / "a"))
        said = (parsed.frames, parsed.canvas_size, parsed.duration)
        assert any(value is not None for value in said), (
            "read_back() returned a ReadBack with no frame count, canvas size or duration: "
            "the checks of what was written would check nothing"
        )

    def test_frame_count_and_canvas(self, instance: Any, tmp_path: Path) -> None:
        """The output declares ``num_frames_at(fps)`` frames (where it has frames), the
        expected canvas, and lasts the animation's duration within a frame (where it says)."""
        animation = self.make_animation()
        parsed = self._read(self._export(instance, tmp_path / "a"))
        expected = animation.num_frames_at(self.export_fps)
        if parsed.frames is not None:
            assert parsed.frames == expected, f"{parsed.frames} frames; duration x fps = {expected}"
        if parsed.canvas_size is not None:
            expected_size = self.expected_canvas_size(animation)
            assert tuple(parsed.canvas_size) == expected_size, (
                f"output declares {tuple(parsed.canvas_size)}, expected {expected_size}"
            )
        if parsed.duration is not None:
            assert abs(parsed.duration - animation.duration) <= 1 / self.export_fps + 1e-6, (
                f"output lasts {parsed.duration:.3f} s, the animation {animation.duration:.3f} s"
            )

    def test_follows_the_frame_rate(self, instance: Any, tmp_path: Path) -> None:
        """Exported at ``export_fps`` and at twice it, the output has each rate's frames."""
        animation = self.make_animation()
        counts = {}
        for fps in (self.export_fps, 2 * self.export_fps):
            parsed = self._read(self._export(instance, tmp_path / f"fps{fps:g}", fps=fps))
            counts[fps] = (parsed.frames, animation.num_frames_at(fps))
        if all(found is None for found, _ in counts.values()):
            pytest.skip("the output has no frames (a format continuous in time)")
        for fps, (found, expected) in counts.items():
            assert found == expected, (
                f"exported at {fps:g} fps: {found} frames, expected {expected} (duration x fps)"
            )

    def test_draws_where_the_strokes_are(self, instance: Any, tmp_path: Path) -> None:
        """The first frame read back lies where the animation's strokes are at t = 0: its
        control points within ``point_tolerance`` (vector formats, in dmt's pixels), or its
        ink centred on the strokes within ``ink_tolerance`` (raster formats)."""
        animation = self.make_animation()
        if self.expected_canvas_size(animation) != animation.canvas_size:
            pytest.skip("the output is not drawn on the animation's canvas")
        parsed = self._read(self._export(instance, tmp_path / "a"))
        truth = animation.control_points(0.0)[0]
        if parsed.points is not None:
            points = np.asarray(parsed.points, np.float64)
            assert points.shape == truth.shape, (
                f"read {points.shape} control points, the animation has {truth.shape}"
            )
            off = float(np.abs(points - truth).max())
            assert off <= self.point_tolerance, (
                f"control points read back are up to {off:.2f} px from the animation's "
                f"(tolerance {self.point_tolerance} px; y down, pixel centres at integers)"
            )
        elif parsed.first_image is not None:
            ink = np.asarray(parsed.first_image, np.float64)
            assert ink.sum() > 0, "the first frame is blank"
            rows, columns = np.indices(ink.shape)
            centre = np.array([(ink * columns).sum(), (ink * rows).sum()]) / ink.sum()
            expected = _curve_centre(truth)
            off = float(np.linalg.norm(centre - expected))
            assert off <= self.ink_tolerance, (
                f"the first frame's ink is centred at {centre.round(2)}, the strokes at "
                f"{expected.round(2)} (x, y; tolerance {self.ink_tolerance} px)"
            )
        else:
            pytest.skip("the read-back has neither points nor a first image to compare")


def _curve_centre(points: np.ndarray) -> np.ndarray:
    """(2,) arc-length centre of (S, 3k + 1, 2) cubic strokes: where uniform ink would centre."""
    from dmt_core.motion.bezier import stroke_samples

    along = stroke_samples(points[None], per_segment=200)[0]  # (S, K, 2)
    middles = (along[:, 1:] + along[:, :-1]) / 2
    lengths = np.linalg.norm(np.diff(along, axis=1), axis=-1)[..., None]
    return (middles * lengths).sum(axis=(0, 1)) / lengths.sum()


def _snapshot(path: Path) -> dict[str, bytes]:
    if path.is_file():
        return {path.name: path.read_bytes()}
    return {
        str(p.relative_to(path)): p.read_bytes() for p in sorted(path.rglob("*")) if p.is_file()
    }
