from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from dmt_core import InputError, OutputExistsError, ShapeError
from dmt_core.data.atomic import atomic_path
from dmt_core.pipeline.output.export import export_animation, output_paths
from dmt_core.progress import ProgressStage, ProgressUpdate
from dmt_core.shape_checks import check_shape
from dmt_core.testing import samples
from dmt_plugins.exporters.native import NativeExporter


def test_failed_write_leaves_nothing_and_keeps_the_old_file(tmp_path: Path) -> None:
    target = tmp_path / "out.txt"
    target.write_text("old")
    with pytest.raises(RuntimeError), atomic_path(target) as temp:
        temp.write_text("half")
        raise RuntimeError("disk full")
    assert target.read_text() == "old"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out.txt"]


def test_refuses_existing_unless_forced_and_checks_the_folder(tmp_path: Path) -> None:
    target = tmp_path / "out.txt"
    target.write_text("old")
    with pytest.raises(OutputExistsError, match="pass --force"), atomic_path(target, force=False):
        pass
    with atomic_path(tmp_path / "new.txt", force=False) as temp:
        temp.write_text("new")
    assert (tmp_path / "new.txt").read_text() == "new"
    with pytest.raises(InputError, match="does not exist"), atomic_path(tmp_path / "no" / "x"):
        pass


def test_directory_outputs_replace_atomically(tmp_path: Path) -> None:
    target = tmp_path / "frames"
    for content in ("first", "second"):
        with atomic_path(target, directory=True) as temp:
            (temp / "0.svg").write_text(content)
    assert [p.read_text() for p in target.iterdir()] == ["second"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["frames"]


def test_an_output_name_depends_on_its_exporter_alone() -> None:
    """One rule: ``stem + suffix``; the overlay is sketch-overlay.mp4 with or without mp4."""
    from dmt_core.plugin.registry import get_plugin

    def names(*chosen: str) -> list[str]:
        exporters = [get_plugin("exporter", name) for name in chosen]
        return [p.name for p in output_paths(exporters, Path("o"))]

    assert names("overlay") == ["sketch-overlay.mp4"]
    assert names("mp4", "overlay") == ["sketch.mp4", "sketch-overlay.mp4"]
    assert names("dmt", "svg-frames", "png") == ["sketch.dmt", "sketch-svg-frames", "sketch-png"]
    assert names("png") == ["sketch-png"]


def test_two_exporters_writing_one_file_are_refused() -> None:
    class Twin(NativeExporter):
        name = "twin"

    with pytest.raises(InputError, match="exporters 'dmt' and 'twin' both write"):
        output_paths([NativeExporter(), Twin()], Path("o"))


def test_export_checks_every_path_before_writing(tmp_path: Path) -> None:
    animation = samples.sample_animation()
    existing = tmp_path / "b.dmt"
    existing.write_text("keep")
    exporters = [NativeExporter(), NativeExporter()]
    with pytest.raises(OutputExistsError):
        export_animation(animation, exporters, [tmp_path / "a.dmt", existing])
    assert not (tmp_path / "a.dmt").exists() and existing.read_text() == "keep"
    updates: list[ProgressUpdate] = []
    export_animation(
        animation, exporters, [tmp_path / "a.dmt", existing], force=True, progress=updates.append
    )
    assert [u.completed for u in updates] == [0, 1, 2, 2] and updates[-1].done
    with pytest.raises(InputError, match="frame rate"):
        export_animation(animation, exporters[:1], [tmp_path / "c.dmt"], fps=0)


def test_progress_stage_without_callback_is_silent() -> None:
    with ProgressStage(None, "x", total=2) as stage:
        stage.advance(loss=0.1)
    assert stage.completed == 1


def test_check_shape_binds_symbols_and_reports_both_shapes() -> None:
    bound = check_shape(np.zeros((2, 3, 4, 2)), ("B", "S", 4, 2), "points")
    assert bound == {"B": 2, "S": 3}
    with pytest.raises(ShapeError, match=r"widths: expected shape \(B=2, S=3\), got \(2, 4\)"):
        check_shape(np.zeros((2, 4)), ("B", "S"), "widths", bound)
    assert check_shape(np.zeros((5, 6, 7, 2)), ("*", "T", 2), "x") == {"T": 7}


def test_file_masker_errors(tmp_path: Path) -> None:
    from dmt_core import Video
    from dmt_plugins.maskers.files import FileMasker

    video = Video.open(samples.write_sample_video(tmp_path / "frames"))
    with pytest.raises(InputError, match="needs a folder"):
        FileMasker().masks(video)
    short = samples.write_sample_masks(tmp_path / "short", num_frames=3)
    with pytest.raises(InputError, match="holds 3 images but the clip has 8 frames"):
        FileMasker(FileMasker.Options(folder=short)).masks(video)
    wrong = tmp_path / "wrong"
    wrong.mkdir()
    for t in range(8):
        import cv2

        cv2.imwrite(str(wrong / f"{t}.png"), np.zeros((10, 10), np.uint8))
    with pytest.raises(InputError, match="is 10x10 but the frames are 64x48"):
        FileMasker(FileMasker.Options(folder=wrong)).masks(video)
