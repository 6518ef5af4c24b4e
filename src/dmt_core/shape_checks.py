"""Shape checks for arrays and tensors, with errors that name expected and actual shapes.

Shapes are written as tuples whose entries are fixed sizes (``2``), named symbols (``"T"``) or
``"*"`` for any number of leading dimensions. Symbols bind on first use, so passing the same
``bindings`` dict to several checks ensures e.g. that ``positions`` (T, N, 2) and ``visible`` (T, N)
agree on T and N.
"""

from __future__ import annotations

from collections.abc import MutableMapping, Sequence
from typing import Any

from dmt_core.errors import ShapeError

Dim = int | str


def check_shape(
    value: Any,
    expected: Sequence[Dim],
    what: str,
    bindings: MutableMapping[str, int] | None = None,
) -> dict[str, int]:
    """Check ``value.shape`` against ``expected`` and return the symbol bindings.

    Args:
        value: anything with a ``shape`` (numpy array, torch tensor).
        expected: e.g. ``("B", "S", 4, 2)`` or ``("*", "T", 2)``; ``"*"`` may only come first.
        what: the argument's name, used in the error message.
        bindings: symbol sizes already known; updated in place with new ones.

    Raises:
        ShapeError: naming the expected shape (with known symbols filled in) and the actual one.
    """
    bound: MutableMapping[str, int] = {} if bindings is None else bindings
    shape = tuple(int(s) for s in getattr(value, "shape", ()))
    dims = list(expected)
    leading = bool(dims) and dims[0] == "*"
    if leading:
        dims = dims[1:]
        if len(shape) < len(dims):
            raise ShapeError(what, expected, shape, f"need at least {len(dims)} dimensions")
        core = shape[len(shape) - len(dims) :]
    else:
        if len(shape) != len(dims):
            raise ShapeError(what, _filled(expected, bound), shape, f"need {len(dims)} dimensions")
        core = shape
    for index, (dim, size) in enumerate(zip(dims, core, strict=True)):
        if isinstance(dim, int):
            if size != dim:
                raise ShapeError(
                    what,
                    _filled(expected, bound),
                    shape,
                    f"dimension {index} must be {dim}",
                )
        elif dim in bound:
            if size != bound[dim]:
                raise ShapeError(
                    what,
                    _filled(expected, bound),
                    shape,
                    f"{dim} must be {bound[dim]} to match the other inputs",
                )
        else:
            bound[dim] = size
    return dict(bound)


def _filled(expected: Sequence[Dim], bound: MutableMapping[str, int]) -> tuple[object, ...]:
    return tuple(f"{d}={bound[d]}" if isinstance(d, str) and d in bound else d for d in expected)
