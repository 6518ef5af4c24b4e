from __future__ import annotations

import enum
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import pytest

from dmt_core import OptionError
from dmt_core.plugin.options import build_options, describe_options, format_value, option


class Mode(enum.Enum):
    FAST = "fast"
    SLOW = "slow"


@dataclass(frozen=True)
class Sample:
    count: int = option(4, "how many", minimum=1, maximum=10)
    scale: float = option(1.5, "a factor", minimum=0)
    flag: bool = option(False, "a switch")
    label: str = option("x", "a name")
    file: Path | None = option(None, "a file")
    kind: Literal["a", "b"] = option("a", "a choice")
    mode: Mode = option(Mode.FAST, "an enum")
    size: tuple[int, int] = option((2, 3), "two ints")
    levels: tuple[float, ...] = option((0.5,), "any floats")


@pytest.mark.parametrize(
    ("key", "text", "value"),
    [
        ("count", "7", 7),
        ("scale", "2", 2.0),
        ("flag", "yes", True),
        ("flag", "Off", False),
        ("label", "hello", "hello"),
        ("file", "a/b.onnx", Path("a/b.onnx")),
        ("file", "none", None),
        ("kind", "b", "b"),
        ("mode", "slow", Mode.SLOW),
        ("size", "4, 5", (4, 5)),
        ("levels", "1,2,3", (1.0, 2.0, 3.0)),
    ],
)
def test_strings_are_parsed_by_field_type(key, text, value) -> None:
    assert getattr(build_options(Sample, {key: text}, "test"), key) == value


@pytest.mark.parametrize(
    ("values", "message"),
    [
        ({"nope": 1}, r"has no option 'nope'; its options: count, file, flag"),
        ({"count": "many"}, r"option 'count': 'many' is not an integer \(expected int\)"),
        ({"count": "0"}, "must be >= 1, got 0"),
        ({"count": 11}, "must be <= 10"),
        ({"scale": "inf"}, "not a finite number"),
        ({"flag": "maybe"}, "not a boolean"),
        ({"kind": "c"}, "not one of a, b"),
        ({"size": "1,2,3"}, "need 2 comma-separated values"),
        ({"count": True}, "not an integer"),
        ({"label": 3}, "not a string"),
    ],
)
def test_bad_values_name_owner_key_and_type(values, message) -> None:
    with pytest.raises(OptionError, match=message):
        build_options(Sample, values, "exporter 'x'")


def test_typed_values_from_toml_are_checked_not_reparsed() -> None:
    built = build_options(Sample, {"count": 3, "scale": 2, "size": [7, 8]}, "t")
    assert (built.count, built.scale, built.size) == (3, 2.0, (7, 8))


def test_every_default_round_trips_through_its_string_form() -> None:
    defaults = Sample()
    for info in describe_options(Sample):
        parsed = build_options(Sample, {info.key: format_value(info.default)}, "t")
        assert getattr(parsed, info.key) == getattr(defaults, info.key)


def test_describe_options() -> None:
    infos = {i.key: i for i in describe_options(Sample)}
    assert infos["file"].type == "path | none"
    assert infos["kind"].type == "a|b"
    assert infos["size"].type == "int,int"
    assert infos["count"].help == "how many"


def test_post_init_validation_becomes_option_error() -> None:
    @dataclass(frozen=True)
    class Pair:
        low: int = option(0, "low")
        high: int = option(1, "high")

        def __post_init__(self) -> None:
            if self.low >= self.high:
                raise ValueError("low must be below high")

    with pytest.raises(OptionError, match="low must be below high"):
        build_options(Pair, {"low": "5"}, "t")


def test_mutable_defaults_are_refused() -> None:
    with pytest.raises(TypeError, match="immutable"):
        option([1], "a list")


def test_a_mapping_from_a_repeated_flag_is_its_pairs_in_order() -> None:
    """``--weight geometric=2 --weight semantic=0,consistency=1`` reaches the settings as the
    flag's values, not joined into one string to be split again; later pairs win."""
    from dmt_core.pipeline.settings.run_config import RunConfig

    config = RunConfig.from_values(
        {"weights": ["geometric=2", "semantic=0,consistency=1", "geometric=3"]}
    )
    assert (config.weights["geometric"], config.weights["semantic"]) == (3.0, 0.0)
    assert config.weights["consistency"] == 1.0
    with pytest.raises(OptionError, match="is not a table of KEY=VALUE"):
        RunConfig.from_values({"weights": [1, 2]})
