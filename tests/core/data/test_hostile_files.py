"""Hostile images and configs: refused from what they declare, before they cost memory."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import cv2
import numpy as np
import pytest

from dmt_core.errors import InputError
from dmt_plugins.maskers.common import read_mask_image
from tests.support.hostile import png_bomb

MEASURE_MASK = """
import resource, sys
from dmt_core.errors import DmtError
from dmt_plugins.maskers.common import read_mask_image
try:
    read_mask_image(sys.argv[1], (64, 48))
except DmtError as error:
    print("refused:", error, file=sys.stderr)
print(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss)
"""


def mask_peak_kib(path: Path) -> int:
    done = subprocess.run(
        [sys.executable, "-c", MEASURE_MASK, str(path)], capture_output=True, text=True, check=True
    )
    return int(done.stdout.split()[-1])


@pytest.fixture(scope="module")
def huge_mask(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """12000 x 12000 black pixels (144 MB decoded) in a few hundred KB."""
    return png_bomb(tmp_path_factory.mktemp("mask") / "00000.png", 12000, 12000)


def test_a_huge_mask_is_refused_by_its_header(huge_mask: Path, tmp_path: Path) -> None:
    assert huge_mask.stat().st_size < 2**20
    with pytest.raises(InputError, match=r"is 12000x12000 but the frames are 64x48$"):
        read_mask_image(huge_mask, (64, 48))
    beyond = png_bomb(tmp_path / "beyond.png", 20000, 20000)
    with pytest.raises(InputError, match="is too large to decode safely"):
        read_mask_image(beyond, (64, 48))
    real = tmp_path / "real.png"
    cv2.imwrite(str(real), np.full((48, 64), 255, np.uint8))
    assert read_mask_image(real, (64, 48)).shape == (48, 64)
    # Peak RSS of refusing it against reading a real mask: decoding it first cost 144 MB.
    assert mask_peak_kib(huge_mask) - mask_peak_kib(real) < 16 * 1024


def forged_onnx(path: Path, dims: list[int], raw: bytes) -> Path:
    """A one-node ONNX model whose initializer declares ``dims`` float32 over ``raw`` bytes."""
    import onnx
    from onnx import TensorProto, helper

    weight = TensorProto(name="w", data_type=TensorProto.FLOAT, dims=dims, raw_data=raw)
    graph = helper.make_graph(
        [helper.make_node("Identity", ["w"], ["y"])],
        "g",
        [],
        [helper.make_tensor_value_info("y", TensorProto.FLOAT, dims)],
        [weight],
    )
    onnx.save(helper.make_model(graph), str(path))
    return path


def test_onnx_files_are_checked_before_a_session(tmp_path: Path, monkeypatch) -> None:
    from dmt_core.errors import PluginError
    from dmt_plugins import onnx_session

    good = forged_onnx(tmp_path / "good.onnx", [2, 2], bytes(16))
    model, external = onnx_session.parse_model(good, "model 'good.onnx'")
    assert len(model.graph.node) == 1 and not external
    forged = forged_onnx(tmp_path / "forged.onnx", [100000, 1000], bytes(16))
    with pytest.raises(PluginError, match=r"tensor 'w' declares 100000 x 1000 but holds 16 bytes"):
        onnx_session.cpu_session(forged, "model 'forged.onnx'")
    monkeypatch.setattr(onnx_session, "MAX_NODES", 0)
    with pytest.raises(PluginError, match="has 1 graph nodes; dmt accepts at most 0"):
        onnx_session.parse_model(good, "model 'good.onnx'")
    monkeypatch.setattr(onnx_session, "MAX_MODEL_BYTES", 10)
    with pytest.raises(PluginError, match=r"dmt parses ONNX files of at most 10 bytes"):
        onnx_session.parse_model(good, "model 'good.onnx'")


def test_vertex_text_files_are_bounded(tmp_path: Path, monkeypatch) -> None:
    from dmt_core.errors import FormatError
    from dmt_plugins.trackers import vertices

    deep = tmp_path / "deep.json"
    deep.write_text('{"positions": ' + "[" * 100_000 + "]" * 100_000 + "}")
    with pytest.raises(FormatError, match="the JSON nests deeper than any vertex file"):
        vertices.read_vertex_file(deep)
    table = tmp_path / "table.csv"
    table.write_text("frame,point,x,y\n" + "0,0,1.0,2.0\n" * 100)
    monkeypatch.setattr(vertices, "MAX_TEXT_BYTES", 1000)
    with pytest.raises(FormatError, match=r"is 1\.2 KiB; dmt reads \.csv vertex files of at most"):
        vertices.read_vertex_file(table)


def test_configs_and_records_are_bounded(tmp_path: Path, monkeypatch) -> None:
    from dmt_core.data import text_files
    from dmt_core.errors import FormatError

    deep_toml = tmp_path / "deep.toml"
    deep_toml.write_text("x = " + "[" * 50_000 + "]" * 50_000 + "\n")
    with pytest.raises(FormatError, match="nests values more than 32 levels deep"):
        text_files.read_toml(deep_toml, "config 'deep.toml'")
    deep_json = tmp_path / "run.json"
    deep_json.write_text("[" * 40 + "]" * 40)  # parses, but deeper than any record
    with pytest.raises(FormatError, match=r"run record 'run\.json' nests values more than 32"):
        text_files.read_json(deep_json, "run record 'run.json'")
    flat = tmp_path / "flat.toml"
    flat.write_text("[run]\nstrokes = 3\nweights = { semantic = 0.5 }\n")
    assert text_files.read_toml(flat, "c") == {"run": {"strokes": 3, "weights": {"semantic": 0.5}}}
    monkeypatch.setattr(text_files, "MAX_BYTES", 10)
    with pytest.raises(FormatError, match=r"is 47 bytes; dmt reads files of this kind of at most"):
        text_files.read_toml(flat, "c")
