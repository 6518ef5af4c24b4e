"""The builtin track sources: contracts, accuracy on the sample clip, and their inputs."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from dmt_core import InputError, PluginError, Video
from dmt_core.data.frames import FrameRange
from dmt_core.testing import TrackerContract, samples
from dmt_plugins.trackers.common import Clip, sample_queries
from dmt_plugins.trackers.flow import FlowTracker
from dmt_plugins.trackers.lk import LucasKanadeTracker
from dmt_plugins.trackers.onnx_tracker import OnnxTracker
from dmt_plugins.trackers.vertices import VertexTracker
from tests.support.onnx_models import export_template_tracker, export_wrong_model


class TestLucasKanade(TrackerContract):
    plugin = LucasKanadeTracker
    distribution = "dmt-sketch"
    resize_option = "scale"

    def make_options(self, tmp_path: Path) -> Any:
        return LucasKanadeTracker.Options(points=40)


class TestFlow(TrackerContract):
    plugin = FlowTracker
    distribution = "dmt-sketch"
    resize_option = "scale"

    def make_options(self, tmp_path: Path) -> Any:
        return FlowTracker.Options(points=40)


class TestOnnx(TrackerContract):
    plugin = OnnxTracker
    distribution = "dmt-sketch"
    resize_option = "scale"
    # The template model (a toy matcher, exact at full size) finds the square's top-left corner
    # within 3.1 video pixels at half size, where its template window is mostly flat ground.
    resize_tolerance = 3.5

    def make_options(self, tmp_path: Path) -> Any:
        model = export_template_tracker(tmp_path / "tracker.onnx")
        return OnnxTracker.Options(model=model, window=4, step=2, points=20)


class TestVertices(TrackerContract):
    plugin = VertexTracker
    distribution = "dmt-sketch"

    def make_options(self, tmp_path: Path) -> Any:
        file = tmp_path / "vertices.npz"
        corners = samples.square_corners()
        np.savez(file, positions=corners, fps=8.0, size=np.array(samples.SAMPLE_SIZE))
        return VertexTracker.Options(file=file)


@pytest.fixture
def video(tmp_path: Path) -> Video:
    return Video.open(samples.write_sample_video(tmp_path / "frames"), fps=samples.SAMPLE_FPS)


def corner_queries(frame: int) -> np.ndarray:
    truth = samples.square_corners()
    return np.column_stack([np.full(4, frame), truth[frame]]).astype(np.float32)


@pytest.mark.parametrize("tracker", [LucasKanadeTracker(), FlowTracker()])
@pytest.mark.parametrize("frame", [0, 4, 7])
def test_classical_trackers_follow_the_square_both_ways(
    tracker: Any, frame: int, video: Video
) -> None:
    tracks = tracker.track(video, queries=corner_queries(frame))
    error = np.linalg.norm(tracks.positions - samples.square_corners(), axis=-1)
    assert error.max() < 0.75, error.max(axis=1)
    assert tracks.visible.mean() > 0.9


def test_onnx_tracker_runs_windows_both_ways(tmp_path: Path, video: Video) -> None:
    model = export_template_tracker(tmp_path / "tracker.onnx")
    for window, step in ((4, 2), (3, 1), (16, 8)):
        tracker = OnnxTracker(OnnxTracker.Options(model=model, window=window, step=step))
        tracks = tracker.track(video, queries=corner_queries(5))
        np.testing.assert_allclose(tracks.positions, samples.square_corners(), atol=1e-3)
        assert tracks.visible.all()


def test_a_file_made_by_the_documented_recipe_tracks_like_the_model(
    tmp_path: Path, video: Video
) -> None:
    """docs/trackers.md's CoTracker3 recipe (dynamo exporter, fixed window and size, open query
    count), applied to the template tracker, gives the tracks of the same model exported with
    everything open and run at that window and size; the clip is resized to the file's size."""
    from tests.support.onnx_models import TemplateTracker, export_by_the_cotracker_recipe

    fixed = export_by_the_cotracker_recipe(TemplateTracker(), tmp_path / "fixed.onnx", 4, (96, 72))
    assert (tmp_path / "fixed.onnx.data").is_file()
    reference = export_template_tracker(tmp_path / "open.onnx")
    options = {"window": 4, "step": 2, "input_size": (96, 72)}
    by_recipe = OnnxTracker(OnnxTracker.Options(model=fixed)).track(
        video, queries=corner_queries(5)
    )
    by_open = OnnxTracker(OnnxTracker.Options(model=reference, **options)).track(
        video, queries=corner_queries(5)
    )
    # The two exporters' graphs round differently; the soft arg-min (temperature 1e-4) turns that
    # into up to 2e-3 px.
    np.testing.assert_allclose(by_recipe.positions, by_open.positions, atol=0.01)
    np.testing.assert_array_equal(by_recipe.visible, by_open.visible)
    np.testing.assert_allclose(by_recipe.positions, samples.square_corners(), atol=0.05)


def test_onnx_model_contract_is_checked(tmp_path: Path, video: Video) -> None:
    wrong = export_wrong_model(tmp_path / "wrong.onnx")
    with pytest.raises(PluginError, match=r"must take a video \(1, T, 3, H, W\) and queries"):
        OnnxTracker(OnnxTracker.Options(model=wrong)).track(video)
    text = tmp_path / "text.onnx"
    text.write_text("not a model")
    with pytest.raises(PluginError, match="not an ONNX model"):
        OnnxTracker(OnnxTracker.Options(model=text)).track(video)
    with pytest.raises(InputError, match=r"needs its model: .*docs/"):
        OnnxTracker().track(video)


def test_sampled_queries_cover_seed_frames_and_respect_masks(video: Video) -> None:
    masks = samples.sample_masks()
    queries = sample_queries(Clip.of(video), 60, 3, "grid", masks, np.random.default_rng(0))
    assert queries.shape == (60, 3)
    assert set(np.unique(queries[:, 0]).astype(int)) == {0, 4, 7}
    pixel = queries[:, 1:].round().astype(int)
    assert masks[queries[:, 0].astype(int), pixel[:, 1], pixel[:, 0]].all()
    corners = sample_queries(Clip.of(video), 12, 1, "corners", None, np.random.default_rng(0))
    assert len(corners) == 12
    tracks = LucasKanadeTracker(LucasKanadeTracker.Options(points=60)).track(video, masks=masks)
    assert tracks.num_points == 60


def test_queries_outside_the_range_are_refused(video: Video) -> None:
    tracker = LucasKanadeTracker()
    with pytest.raises(InputError, match=r"tracked range \[2, 5\)"):
        tracker.track(video, FrameRange(2, 5), queries=corner_queries(6))
    with pytest.raises(InputError, match="select no frame"):
        tracker.track(video, FrameRange(9))


def test_backward_walk_streams_in_chunks(video: Video, monkeypatch: pytest.MonkeyPatch) -> None:
    import dmt_plugins.trackers.common as common

    monkeypatch.setattr(common, "REVERSE_CHUNK", 3)
    clip = Clip.of(video)
    walked = [(index, frame) for index, frame in clip.backward()]
    assert [index for index, _ in walked] == list(range(7, -1, -1))
    forward = dict(clip.forward())
    assert all(np.array_equal(frame, forward[index]) for index, frame in walked)


def test_vertex_files_in_every_format(tmp_path: Path, video: Video) -> None:
    truth = samples.square_corners()
    visible = np.ones(truth.shape[:2], bool)
    visible[3, 1] = False
    # npz with corner-origin pixels, as renderers write them.
    npz = tmp_path / "corner.npz"
    np.savez(npz, positions=truth + 0.5, visible=visible, pixel_origin="corner")
    # world points and a camera that maps them to the same pixels (z = 2, focal 2).
    world = np.concatenate([truth, np.ones((*truth.shape[:2], 1))], -1)
    camera = np.array([[2.0, 0, 0, 0], [0, 2.0, 0, 0], [0, 0, 2.0, 0]])
    projected = tmp_path / "world.npz"
    np.savez(projected, world=world, camera=camera, visible=visible)
    csv_file = tmp_path / "v.csv"
    lines = ["frame,point,x,y,visible"] + [
        f"{t},{n},{truth[t, n, 0]},{truth[t, n, 1]},{int(visible[t, n])}"
        for t in range(truth.shape[0])
        for n in range(4)
    ]
    csv_file.write_text("\n".join(lines))
    json_file = tmp_path / "v.json"
    json_file.write_text(json.dumps({"positions": truth.tolist(), "visible": visible.tolist()}))
    for file in (npz, projected, csv_file, json_file):
        tracks = VertexTracker(VertexTracker.Options(file=file)).track(video)
        np.testing.assert_allclose(tracks.positions, truth, atol=1e-4, err_msg=str(file))
        np.testing.assert_array_equal(tracks.visible, visible)
    chosen = VertexTracker(VertexTracker.Options(file=npz)).track(
        video, queries=corner_queries(2)[::-1]
    )
    np.testing.assert_allclose(chosen.positions, truth[:, ::-1], atol=1e-4)


def test_vertex_file_errors(tmp_path: Path, video: Video) -> None:
    short = tmp_path / "short.npz"
    np.savez(short, positions=samples.square_corners()[:3])
    with pytest.raises(InputError, match="has 3 frames; the video has 8"):
        VertexTracker(VertexTracker.Options(file=short)).track(video)
    odd = tmp_path / "odd.npz"
    np.savez(odd, something=np.zeros(3))
    with pytest.raises(Exception, match="needs 'positions'"):
        VertexTracker(VertexTracker.Options(file=odd)).track(video)
    with pytest.raises(InputError, match="needs its file"):
        VertexTracker().track(video)
