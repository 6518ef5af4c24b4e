"""Array archives (tracks, checkpoints, .dmt) are checked before they are decompressed: hostile
declarations are refused in one line naming what the file declares, with bounded memory."""

from __future__ import annotations

import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest

from dmt_core import SketchAnimation, Tracks
from dmt_core.data.archive import ArchiveLimits, read_arrays, size_text
from dmt_core.errors import FormatError
from dmt_core.testing import samples
from tests.support.hostile import bomb, forged, npy_header, write_npy

#: A bomb above the 64 MiB floor: 128 MiB of float32 zeros, about 130 KB on disk.
BOMB_SHAPE = (4096, 4096, 2)


@pytest.fixture(scope="module")
def tracks_bomb(tmp_path_factory: pytest.TempPathFactory) -> Path:
    visible = np.ones(BOMB_SHAPE[:2], bool)
    path = tmp_path_factory.mktemp("bomb") / "tracks.npz"
    return bomb(path, "positions", BOMB_SHAPE, {"visible": visible[:1, :1]})


def test_reads_what_numpy_writes(tmp_path: Path) -> None:
    arrays = {
        "a": np.arange(12, dtype=np.float32).reshape(3, 4),
        "b": np.array(True),
        "c": np.zeros((0, 2)),
        "d": np.asfortranarray(np.eye(3)),
    }
    for save in (np.savez, np.savez_compressed):
        save(tmp_path / "x.npz", **arrays)
        found = read_arrays(tmp_path / "x.npz", "x")
        assert found.keys() == arrays.keys()
        for key, array in arrays.items():
            np.testing.assert_array_equal(found[key], array)
            assert found[key].dtype == array.dtype


def test_a_bomb_is_refused_by_what_it_declares(tracks_bomb: Path) -> None:
    assert tracks_bomb.stat().st_size < 2**20
    with pytest.raises(FormatError) as caught:
        Tracks.load(tracks_bomb)
    message = str(caught.value)
    assert "tracks file" in message and "positions.npy declares 4096 x 4096 x 2 float32" in message
    assert "(128 MiB)" in message and "decompression bomb" in message and "\n" not in message


def test_the_limits_are_named(tmp_path: Path) -> None:
    huge = forged(
        tmp_path / "huge.npz", {"positions.npy": npy_header((100000, 10000, 2)) + bytes(16)}
    )
    with pytest.raises(
        FormatError,
        match=r"declares 100000 x 10000 x 2 float32 \(7\.5 GiB\); dmt "
        r"accepts at most 2\.0 GiB per array",
    ):
        read_arrays(huge, "tracks file 'huge.npz'")
    total = tmp_path / "total.npz"
    np.savez(total, a=np.zeros(250, np.float32), b=np.zeros(250, np.float32))
    with pytest.raises(
        FormatError, match=r"declares 2\.0 KiB of arrays or more; dmt reads at most 1\.5 KiB"
    ):
        read_arrays(total, "t", ArchiveLimits(total_bytes=1500))
    many = tmp_path / "many.npz"
    with zipfile.ZipFile(many, "w") as archive:
        for index in range(65):
            write_npy(archive, f"a{index}", np.zeros(1))
    with pytest.raises(FormatError, match="holds 65 members; dmt reads at most 64"):
        read_arrays(many, "m")


def test_headers_that_disagree_with_their_data(tmp_path: Path) -> None:
    short = forged(tmp_path / "short.npz", {"positions.npy": npy_header((1000, 100)) + bytes(10)})
    expected = (
        r"declares 1000 x 100 float32 \(391 KiB\) but the archive holds 10 bytes "
        r"for it: the file is truncated or inconsistent"
    )
    with pytest.raises(FormatError, match=expected):
        read_arrays(short, "s")
    garbage = forged(tmp_path / "garbage.npz", {"positions.npy": b"\x93NUMPY\x01\x00" + bytes(40)})
    with pytest.raises(FormatError, match=r"positions\.npy is not a readable \.npy array"):
        read_arrays(garbage, "g")


def test_python_objects_are_refused_as_such(tmp_path: Path) -> None:
    np.savez(tmp_path / "objects.npz", positions=np.array([{"a": 1}], dtype=object))
    with pytest.raises(FormatError, match="holds Python objects, which need unpickling; dmt never"):
        Tracks.load(tmp_path / "objects.npz")


def test_a_dmt_file_with_a_bomb_inside(tmp_path: Path) -> None:
    source = tmp_path / "a.dmt"
    samples.sample_animation().save(source)
    hostile = tmp_path / "hostile.dmt"
    with zipfile.ZipFile(source) as good:
        header = good.read("header.json")
        coefficients = good.read("coefficients.npy")
    bomb(hostile, "widths", (8192, 8192), {})
    with zipfile.ZipFile(hostile, "a") as archive:
        archive.writestr("header.json", header)
        archive.writestr("coefficients.npy", coefficients)
    with pytest.raises(FormatError, match=r"animation file .* widths\.npy declares 8192 x 8192"):
        SketchAnimation.load(hostile)
    nested = tmp_path / "nested.dmt"
    with zipfile.ZipFile(source) as good, zipfile.ZipFile(nested, "w") as archive:
        for name in good.namelist():
            data = good.read(name)
            archive.writestr(name, "[" * 100_000 if name == "header.json" else data)
    with pytest.raises(FormatError, match="is damaged"):
        SketchAnimation.load(nested)


MEASURE = """
import resource, sys
from dmt_core import SketchAnimation, Tracks
from dmt_core.errors import DmtError
read = {"tracks": Tracks.load, "animation": SketchAnimation.load}[sys.argv[1]]
try:
    read(sys.argv[2])
except DmtError as error:
    print("refused:", error, file=sys.stderr)
print(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss)
"""


def peak_kib(kind: str, path: Path) -> int:
    done = subprocess.run(
        [sys.executable, "-c", MEASURE, kind, str(path)], capture_output=True, text=True, check=True
    )
    return int(done.stdout.split()[-1])


def test_refusing_a_bomb_costs_no_memory(tracks_bomb: Path, tmp_path: Path) -> None:
    """Peak RSS of a process that refuses the 128 MiB bomb against one that reads a real
    tracks file: within 16 MiB (decompressing it first cost its 128 MiB and more)."""
    real = tmp_path / "real.npz"
    rng = np.random.default_rng(0)
    positions = rng.uniform(0, 60, (24, 50, 2)).astype(np.float32)
    Tracks(positions, np.ones((24, 50), bool), 24.0, (64, 64)).save(real)
    baseline = peak_kib("tracks", real)
    assert peak_kib("tracks", tracks_bomb) - baseline < 16 * 1024, size_text(baseline * 1024)
    animation = tmp_path / "a.dmt"
    samples.sample_animation().save(animation)
    with zipfile.ZipFile(animation) as good:
        members = {name: good.read(name) for name in good.namelist() if name != "widths.npy"}
    hostile = bomb(tmp_path / "hostile.dmt", "widths", (8192, 8192), {})
    with zipfile.ZipFile(hostile, "a") as archive:
        for name, data in members.items():
            archive.writestr(name, data)
    assert peak_kib("animation", hostile) - peak_kib("animation", animation) < 16 * 1024


def test_every_array_reader_refuses_the_bomb(tracks_bomb: Path) -> None:
    """Tracks, queries, vertex files, checkpoints and saved masks all read through the same
    checks: the one bomb is refused by each, naming its file."""
    from dmt_cli.track_cmd import read_queries
    from dmt_core.pipeline.optimise.checkpoint import load_checkpoint
    from dmt_core.pipeline.output.run_folder import load_canvas_masks
    from dmt_plugins.trackers.vertices import read_vertex_file

    readers = {
        "queries file": lambda: read_queries(tracks_bomb),
        "vertex file": lambda: read_vertex_file(tracks_bomb),
        "checkpoint": lambda: load_checkpoint(tracks_bomb, {}),
        "masks file": lambda: load_canvas_masks(tracks_bomb),
    }
    for named, read in readers.items():
        with pytest.raises(FormatError, match=f"^{named} .*decompression bomb"):
            read()
