"""The studio's request bodies read field by field: a wrong type, a missing field or a number out
of range is an :class:`~dmt_core.errors.InputError` naming the field (a 400 with one line),
never a Python error from deep in a handler (a 500)."""

from __future__ import annotations

import json
import math
from typing import Any

from dmt_core.errors import InputError

#: Coordinates and frame numbers beyond this are no picture's.
LARGEST = 1e7
#: The largest JSON body read, bytes (a brushed mask of a 4K frame as a PNG data URL is a few
#: MiB); a longer one is refused before it is read whole.
MAX_JSON_BYTES = 32 * 2**20


async def read_json(request: Any, empty_ok: bool = False) -> dict[str, Any]:
    """The request's body as a JSON object (:func:`json_object`), read up to
    :data:`MAX_JSON_BYTES`."""
    declared = request.headers.get("content-length", "")
    if declared.isdigit() and int(declared) > MAX_JSON_BYTES:
        raise InputError(f"the request body is {declared} bytes, over {MAX_JSON_BYTES}")
    raw = bytearray()
    async for chunk in request.stream():
        raw += chunk
        if len(raw) > MAX_JSON_BYTES:
            raise InputError(f"the request body is over {MAX_JSON_BYTES} bytes")
    return json_object(bytes(raw), empty_ok)


def json_object(raw: bytes, empty_ok: bool = False) -> dict[str, Any]:
    """The body as a JSON object (``{}`` for an empty body where ``empty_ok``)."""
    if not raw.strip() and empty_ok:
        return {}
    try:
        body = json.loads(raw)
    except (json.JSONDecodeError, UnicodeDecodeError) as error:
        raise InputError(f"the request body is not JSON: {error}") from None
    if not isinstance(body, dict):
        raise InputError(f"the request body must be a JSON object, not {type(body).__name__}")
    return body


def required(body: dict[str, Any], key: str) -> Any:
    if key not in body:
        raise InputError(f"the request lacks the field {key!r}")
    return body[key]


def number(value: Any, name: str) -> float:
    """A finite number within :data:`LARGEST` (bools are not numbers here)."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise InputError(f"{name} must be a number, not {json.dumps(value)[:40]}")
    if not math.isfinite(value) or abs(value) > LARGEST:
        raise InputError(f"{name} must be a finite number under {LARGEST:g}, not {value}")
    return float(value)


def integer(value: Any, name: str) -> int:
    found = number(value, name)
    if found != int(found):
        raise InputError(f"{name} must be a whole number, not {value}")
    return int(found)


def numbers(value: Any, name: str, length: int) -> list[float]:
    """A list of exactly ``length`` numbers."""
    if not isinstance(value, list) or len(value) != length:
        raise InputError(f"{name} must be a list of {length} numbers, not {json.dumps(value)[:40]}")
    return [number(v, f"{name}[{i}]") for i, v in enumerate(value)]


def points(value: Any, name: str = "points") -> list[list[float]]:
    """Clicks ``[[x, y, 1 (on the object) or 0 (off it)], ...]``."""
    if not isinstance(value, list):
        raise InputError(f"{name} must be a list of [x, y, 1 or 0], not {json.dumps(value)[:40]}")
    found = [numbers(p, f"{name}[{i}]", 3) for i, p in enumerate(value)]
    if any(p[2] not in (0.0, 1.0) for p in found):
        raise InputError(f"each of {name} ends with 1 (on the object) or 0 (off it)")
    return found


def text(value: Any, name: str, longest: int = 4096) -> str:
    if not isinstance(value, str) or not value or len(value) > longest:
        raise InputError(f"{name} must be a text of 1 to {longest} characters")
    return value


def mapping(value: Any, name: str) -> dict[str, Any]:
    if not isinstance(value, dict):
        raise InputError(f"{name} must be an object of settings, not {json.dumps(value)[:40]}")
    return value
