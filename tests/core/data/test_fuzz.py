"""Every reader of user files and strings, fed generated garbage: nothing but dmt's documented
errors may come out (no crash, no traceback-worthy exception, no memory blow-up).

Each property runs twice: a few dozen cases in the default suite, and 2000 in the optional run
``pytest -m fuzz``.
"""

from __future__ import annotations

import io
import json
import tempfile
import zipfile
from collections.abc import Callable
from pathlib import Path

import click
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from dmt_core import SketchAnimation, Tracks
from dmt_core.errors import DmtError
from dmt_core.testing import samples

SMALL, LARGE = 30, 2000
SCRATCH = Path(tempfile.mkdtemp(prefix="dmt-fuzz-"))

DTYPES = st.sampled_from(["float32", "float64", "int64", "int8", "bool", "uint8", "<U3"])
ARRAYS = DTYPES.flatmap(
    lambda dtype: hnp.arrays(dtype, hnp.array_shapes(min_dims=0, max_dims=4, max_side=5))
)
JSON = st.recursive(
    st.none() | st.booleans() | st.integers() | st.floats() | st.text(max_size=5),
    lambda inner: (
        st.lists(inner, max_size=4) | st.dictionaries(st.text(max_size=6), inner, max_size=4)
    ),
    max_leaves=20,
)
NUMBER_TEXT = st.one_of(
    st.integers(-(10**15), 10**15).map(str),
    st.floats(allow_nan=True).map(str),
    st.sampled_from(["", "nan", "inf", "-1", "1e300", "x", "true", "0"]),
)


def twice(strategy: st.SearchStrategy, check: Callable[[object], None]):
    """(default-suite test, fuzz-run test) of one property."""

    def build(count: int):
        @settings(
            max_examples=count,
            deadline=None,
            derandomize=count == SMALL,
            suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
        )
        @given(strategy)
        def test(case: object) -> None:
            check(case)

        return test

    return build(SMALL), pytest.mark.fuzz(build(LARGE))


def refuses_cleanly(read: Callable[[], object], *allowed: type[BaseException]) -> None:
    try:
        read()
    except (DmtError, *allowed):
        pass


# --- tracks files (npz) ------------------------------------------------------------------
TRACK_KEYS = st.sampled_from(
    ["tracks", "visible", "fps", "size", "points", "occluded", "frame_indices", "other"]
)


def check_tracks_npz(arrays: dict[str, np.ndarray]) -> None:
    path = SCRATCH / "tracks.npz"
    np.savez(path, **arrays)
    refuses_cleanly(lambda: Tracks.load(path))


def check_tracks_bytes(data: bytes) -> None:
    path = SCRATCH / "bytes.npz"
    path.write_bytes(data)
    refuses_cleanly(lambda: Tracks.load(path, fps=10, size=(8, 8)))


test_tracks_npz, test_tracks_npz_fuzz = twice(
    st.dictionaries(TRACK_KEYS, ARRAYS, max_size=5), check_tracks_npz
)
test_tracks_bytes, test_tracks_bytes_fuzz = twice(
    st.binary(max_size=300) | st.binary(max_size=40).map(lambda b: b"PK\x03\x04" + b),
    check_tracks_bytes,
)


# --- archives whose declarations lie: headers against data, oversized shapes ------------
DECLARED = st.lists(st.one_of(st.integers(0, 8), st.integers(0, 2**40)), min_size=0, max_size=4)


@st.composite
def forged_archive(draw) -> dict[str, bytes]:
    """Members whose .npy headers declare any shape (up to terabytes) and dtype over any
    number of data bytes, beside well-formed ones."""
    from tests.support.hostile import npy_header

    members = {}
    for name in draw(st.lists(TRACK_KEYS, min_size=1, max_size=3, unique=True)):
        shape = tuple(draw(DECLARED))
        dtype = draw(st.sampled_from(["<f4", "<f8", "|b1", "<i8", "|O", "<U3"]))
        data = draw(st.binary(max_size=64))
        members[f"{name}.npy"] = npy_header(shape, dtype) + data
    return members


def check_forged_archive(members: dict[str, bytes]) -> None:
    """Refused cleanly, and without allocating what the headers declare: a declaration of
    terabytes that got as far as numpy would raise MemoryError here, which is not allowed."""
    from tests.support.hostile import forged

    path = forged(SCRATCH / "forged.npz", members)
    refuses_cleanly(lambda: Tracks.load(path, fps=10, size=(8, 8)))


test_forged_archive, test_forged_archive_fuzz = twice(forged_archive(), check_forged_archive)


# --- vertex projection files (npz, JSON, CSV) ---------------------------------------------
VERTEX_KEYS = st.sampled_from(
    ["positions", "visible", "world", "camera", "size", "fps", "pixel_origin", "x"]
)


def read_vertices(path: Path) -> None:
    from dmt_plugins.trackers.vertices import read_vertex_file

    read_vertex_file(path)


def check_vertex_npz(arrays: dict[str, np.ndarray]) -> None:
    path = SCRATCH / "vertices.npz"
    np.savez(path, **arrays)
    refuses_cleanly(lambda: read_vertices(path))


def check_vertex_json(value: object) -> None:
    path = SCRATCH / "vertices.json"
    path.write_text(json.dumps(value))
    refuses_cleanly(lambda: read_vertices(path))


def check_vertex_csv(rows: tuple[list[str], list[list[str]]]) -> None:
    header, body = rows
    path = SCRATCH / "vertices.csv"
    path.write_text("\n".join(",".join(r) for r in [header, *body]) + "\n")
    refuses_cleanly(lambda: read_vertices(path))


CSV_HEADER = st.lists(
    st.sampled_from(["frame", "point", "x", "y", "visible", "z"]), min_size=0, max_size=6
)
test_vertex_npz, test_vertex_npz_fuzz = twice(
    st.dictionaries(VERTEX_KEYS, ARRAYS, max_size=5), check_vertex_npz
)
test_vertex_json, test_vertex_json_fuzz = twice(
    st.dictionaries(VERTEX_KEYS.map(str), JSON, max_size=4) | JSON, check_vertex_json
)
test_vertex_csv, test_vertex_csv_fuzz = twice(
    st.tuples(CSV_HEADER, st.lists(st.lists(NUMBER_TEXT, max_size=6), max_size=6)),
    check_vertex_csv,
)


# --- query files (npz, CSV) ----------------------------------------------------------------
def check_queries_csv(lines: list[list[str]]) -> None:
    from dmt_cli.track_cmd import read_queries

    path = SCRATCH / "queries.csv"
    path.write_text("\n".join(",".join(line) for line in lines))
    refuses_cleanly(lambda: read_queries(path))


test_queries_csv, test_queries_csv_fuzz = twice(
    st.lists(st.lists(NUMBER_TEXT, max_size=4), max_size=5), check_queries_csv
)


# --- the native animation format -------------------------------------------------------
def _good_members() -> dict[str, bytes]:
    path = SCRATCH / "good.dmt"
    samples.sample_animation(strokes=2, degree=2, canvas_size=(16, 16)).save(path)
    with zipfile.ZipFile(path) as archive:
        return {name: archive.read(name) for name in archive.namelist()}


GOOD = _good_members()
HEADER_KEYS = sorted(json.loads(GOOD["header.json"]))


def npy(array: np.ndarray) -> bytes:
    buffer = io.BytesIO()
    np.save(buffer, array, allow_pickle=False)
    return buffer.getvalue()


@st.composite
def damaged_animation(draw) -> dict[str, bytes]:
    members = dict(GOOD)
    header = json.loads(members["header.json"])
    for key in draw(st.lists(st.sampled_from(HEADER_KEYS), max_size=3)):
        header[key] = draw(JSON)
    members["header.json"] = json.dumps(header).encode()
    for name in draw(st.lists(st.sampled_from(["coefficients.npy", "widths.npy"]), max_size=2)):
        members[name] = draw(ARRAYS.map(npy) | st.binary(max_size=64))
    for name in draw(st.lists(st.sampled_from(sorted(GOOD)), max_size=1)):
        members.pop(name, None)
    return members


def check_animation(members: dict[str, bytes]) -> None:
    path = SCRATCH / "fuzzed.dmt"
    with zipfile.ZipFile(path, "w") as archive:
        for name, content in members.items():
            archive.writestr(name, content)
    refuses_cleanly(lambda: SketchAnimation.load(path))


test_animation, test_animation_fuzz = twice(damaged_animation(), check_animation)


# --- config files and -O strings ---------------------------------------------------------
def select(params: dict) -> None:
    from dmt_cli.plugin_options import plugin_selection

    selection = plugin_selection(params, ("exporter", "tracker", "encoder"))
    for kind in ("tracker", "encoder", "exporter"):
        selection.create(kind)


def check_config(text: str) -> None:
    path = SCRATCH / "config.toml"
    path.write_text(text, encoding="utf-8")
    refuses_cleanly(lambda: select({"config_file": path}), click.ClickException)


TOML = st.lists(
    st.one_of(
        st.sampled_from(["[tracker]", "[exporter]", "[encoder]", "[nope]", "[tracker.lk]"]),
        st.builds(
            "{} = {}".format,
            st.sampled_from(["name", "names", "points", "window", "precision", "seed", "x"]),
            st.one_of(NUMBER_TEXT, st.sampled_from(['"lk"', '"svg"', "[1, 2]", '["svg"]', "{}"])),
        ),
        st.text(max_size=12),
    ),
    max_size=8,
).map("\n".join)
OPTION = st.builds(
    "{}.{}{}={}".format,
    st.sampled_from(["tracker", "exporter", "encoder", "masker", "nope", ""]),
    st.sampled_from(["lk.", "svg.", "", "kornia."]),
    st.sampled_from(["points", "window", "precision", "scales", "seed", "nope", ""]),
    st.one_of(NUMBER_TEXT, st.text(max_size=8)),
) | st.text(max_size=20)


def check_options(options: list[str]) -> None:
    refuses_cleanly(lambda: select({"plugin_option": tuple(options)}), click.ClickException)


test_config, test_config_fuzz = twice(TOML, check_config)
test_options, test_options_fuzz = twice(st.lists(OPTION, max_size=4), check_options)
