"""Files from a stranger: no code runs, no other file is read, nothing is written elsewhere."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import onnx
import pytest
import torch

from dmt_core import get_plugin
from dmt_core.errors import InputError, PluginError
from dmt_core.plugin.registry import default_registry
from dmt_core.testing import samples
from tests.support.clip_models import export_tiny_clip


def test_onnx_external_data_only_from_beside_the_model(tmp_path: Path) -> None:
    """ONNX "external data" (tensors in other files, torch's dynamo exporter's default) is read
    from files beside the model only; a model naming a file elsewhere is refused by every
    consumer before anything is read."""
    from dmt_plugins.encoders.onnx_graph import OnnxGraph
    from dmt_plugins.onnx_session import cpu_session

    source = export_tiny_clip(tmp_path / "clip.onnx")
    model = onnx.load(str(source))
    beside = tmp_path / "beside"
    beside.mkdir()
    onnx.save(
        model,
        str(beside / "model.onnx"),
        save_as_external_data=True,
        all_tensors_to_one_file=True,
        location="weights.bin",
        size_threshold=0,
    )
    assert (beside / "weights.bin").exists()
    cpu_session(beside / "model.onnx", "model")  # loads: its data is beside it
    OnnxGraph(beside / "model.onnx")
    hostile = onnx.load(str(beside / "model.onnx"), load_external_data=False)
    for tensor in hostile.graph.initializer:
        for entry in tensor.external_data:
            if entry.key == "location":
                entry.value = "../beside/weights.bin"
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    (elsewhere / "model.onnx").write_bytes(hostile.SerializeToString())
    with pytest.raises(PluginError, match="outside its own folder"):
        cpu_session(elsewhere / "model.onnx", "model")
    with pytest.raises(PluginError, match="outside its own folder"):
        OnnxGraph(elsewhere / "model.onnx")
    clip = get_plugin("encoder", "clip-onnx", model=str(elsewhere / "model.onnx"))
    with pytest.raises(PluginError, match="outside its own folder"):
        clip.encode(torch.zeros(1, 3, 8, 8))
    (beside / "weights.bin").unlink()
    with pytest.raises(PluginError, match="missing"):
        cpu_session(beside / "model.onnx", "model")


def test_exporters_write_only_their_output(tmp_path: Path) -> None:
    """Metadata that looks like paths never becomes one: every exporter writes only what it
    was asked to, inside the output folder."""
    animation = samples.sample_animation(strokes=2, degree=2, canvas_size=(32, 32))
    hostile = {"source": "../../escape", "name": "/tmp/escape", "plugins": {"x": "../x"}}
    animation = dataclasses.replace(animation, metadata=hostile)
    out = tmp_path / "out"
    out.mkdir()
    for name in default_registry().names("exporter"):
        exporter = get_plugin("exporter", name)
        target = out / f"sketch.{name}"
        if name == "overlay":  # reads the recorded video; this animation records no canvas
            with pytest.raises(InputError, match="does not record"):
                exporter.export(animation, target, 6)
            continue
        exporter.export(animation, target, 6)
    outside = [p for p in tmp_path.rglob("*") if out not in p.parents and p != out]
    assert outside == []
    assert all(p.name.startswith("sketch.") for p in out.iterdir())


def test_overlay_reads_only_an_existing_recorded_video(tmp_path: Path) -> None:
    """The overlay reads the video the metadata names (never writes there); a path that is not
    a video is refused in one line and nothing is written."""
    animation = samples.sample_animation(strokes=2, degree=2, canvas_size=(32, 32))
    canvas = {"video_indices": list(range(8)), "box": [0, 0, 32], "video_size": [32, 32]}
    for source in ("../../escape", str(tmp_path)):
        hostile = dataclasses.replace(animation, metadata={"source": source, "canvas": canvas})
        with pytest.raises(InputError):
            get_plugin("exporter", "overlay").export(hostile, tmp_path / "a.mp4", 6)
    assert not (tmp_path / "a.mp4").exists()
