"""Reading the TOML and JSON files a user gives (``--config``, batch manifests, a run's
``run.json``) within stated bounds.

These are a few kilobytes of flat tables. The bounds below are far beyond that and keep a
hostile file from costing much: its size is checked before it is read, and a value nested
deeper than :data:`MAX_DEPTH` is refused (Python's TOML and JSON parsers recurse once per level,
so a file of ``[[[[...`` ended in a RecursionError instead of a message).
"""

from __future__ import annotations

import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

from dmt_core.data.archive import size_text
from dmt_core.errors import FormatError, InputError

#: Largest TOML or JSON file dmt reads (a run.json of 5 000 iterations is about 2 MiB).
MAX_BYTES = 16 * 2**20
#: Deepest nesting of tables, arrays and inline tables dmt reads.
MAX_DEPTH = 32


def read_toml(path: Path, where: str) -> dict[str, Any]:
    """The parsed TOML file.

    Raises:
        InputError: missing or unreadable. FormatError: too large, too deep or not TOML.
    """
    if sys.version_info >= (3, 11):
        import tomllib
    else:  # pragma: no cover - exercised on 3.10 only
        import tomli as tomllib
    return _parsed(path, where, tomllib.loads, tomllib.TOMLDecodeError, "TOML")


def read_json(path: Path, where: str) -> Any:
    """The parsed JSON file; raises as :func:`read_toml`."""
    import json

    return _parsed(path, where, json.loads, ValueError, "JSON")


def _parsed(
    path: Path, where: str, parse: Callable[[str], Any], failure: type[Exception], kind: str
) -> Any:
    text = _bounded_text(path, where)
    try:
        data = parse(text)
    except RecursionError:
        data = _TOO_DEEP
    except failure as error:
        raise FormatError(f"{where} is not valid {kind}: {error}") from None
    if data is _TOO_DEEP or _depth(data) > MAX_DEPTH:
        raise FormatError(f"{where} nests values more than {MAX_DEPTH} levels deep")
    return data


_TOO_DEEP = object()


def _bounded_text(path: Path, where: str) -> str:
    try:
        size = path.stat().st_size
        if size > MAX_BYTES:
            raise FormatError(
                f"{where} is {size_text(size)}; dmt reads files of this kind of at most "
                f"{size_text(MAX_BYTES)}"
            )
        return path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise InputError(f"{where} does not exist") from None
    except (OSError, UnicodeDecodeError) as error:
        raise InputError(f"{where} cannot be read: {error}") from None


def _depth(value: Any) -> int:
    """Levels of nesting (a scalar is 0), stopping once past MAX_DEPTH."""
    stack, deepest = [(value, 0)], 0
    while stack and deepest <= MAX_DEPTH:
        item, level = stack.pop()
        deepest = max(deepest, level)
        children = (
            item.values() if isinstance(item, dict) else item if isinstance(item, list) else ()
        )
        stack.extend((child, level + 1) for child in children)
    return deepest
