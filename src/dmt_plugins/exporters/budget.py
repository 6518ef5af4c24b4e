"""A size budget: the keyframe tolerance and the precision searched until a file fits.

An exporter given ``max_bytes`` writes its file at its own ``tolerance`` and ``precision`` and,
where that is over the budget, at the most accurate coarser pair that fits: the pairs of
:data:`TOLERANCES` (from the option's tolerance up) and precisions (from the option's down to 0)
ordered by the error they allow, ``tolerance + 0.5 * 10 ** -precision`` pixels (the fitted
keyframes' bound plus the rounding), bisected on size (which falls as the error grows). Where
even the coarsest pair is over, the export fails in one line with the smallest size reached.
"""

from __future__ import annotations

import dataclasses
import logging
import os
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from dmt_core.data.atomic import atomic_path
from dmt_core.errors import InputError
from dmt_core.plugin.options import option

LOG = logging.getLogger("dmt.export")
#: Keyframe tolerances tried, pixels at the exported size.
TOLERANCES = (0.25, 0.5, 1.0, 1.5, 2.0, 3.0, 4.0)


def budget_option() -> Any:
    """The ``max_bytes`` option of an exporter that can trade accuracy for size."""
    return option(
        0,
        "largest file size in bytes: coarser keyframes and fewer decimals until it fits "
        "(0: no budget)",
        minimum=0,
    )


@dataclass(frozen=True)
class Fitted:
    """A file's bytes and the tolerance and precision they were written at."""

    data: bytes
    tolerance: float
    precision: int


def error_bound(tolerance: float, precision: int) -> float:
    """The largest error a pair allows, px: the keyframes' tolerance plus the rounding."""
    return tolerance + 0.5 * 10.0**-precision


def candidates(tolerance: float, precision: int) -> list[tuple[float, int]]:
    """Every (tolerance, precision) no more accurate than the given pair, most accurate first."""
    tolerances = sorted({tolerance, *(t for t in TOLERANCES if t > tolerance)})
    pairs = {(t, p) for t in tolerances for p in range(precision, -1, -1)}
    return sorted(pairs, key=lambda pair: (error_bound(*pair), -pair[1]))


def within_budget(
    write: Callable[[float, int], bytes],
    budget: int,
    tolerance: float,
    precision: int,
    what: str,
) -> Fitted:
    """``write(tolerance, precision)``'s bytes at the most accurate pair that fits ``budget``
    (no search where the given pair fits, or without a budget).

    Raises:
        InputError: not even the coarsest pair fits; says the smallest size reached.
    """
    first = write(tolerance, precision)
    if not budget or len(first) <= budget:
        return Fitted(first, tolerance, precision)
    pairs = candidates(tolerance, precision)
    coarsest = write(*pairs[-1])
    if len(coarsest) > budget:
        t, p = pairs[-1]
        raise InputError(
            f"{what} is {len(coarsest)} bytes at its smallest (tolerance {t:g} px, precision "
            f"{p}), over the budget of {budget}; give fewer strokes, a lower frame rate or a "
            "shorter clip"
        )
    low, high, best = 1, len(pairs) - 1, Fitted(coarsest, *pairs[-1])
    while low < high:  # pairs[high] fits; find the first that does
        middle = (low + high) // 2
        data = write(*pairs[middle])
        if len(data) <= budget:
            high, best = middle, Fitted(data, *pairs[middle])
        else:
            low = middle + 1
    LOG.info(
        "%s: %d bytes within the budget of %d at tolerance %g px, precision %d",
        what,
        len(best.data),
        budget,
        best.tolerance,
        best.precision,
    )
    return best


def write_within_budget(
    path: os.PathLike[str], options: Any, render: Callable[[Any], bytes]
) -> None:
    """Write ``render(options)``'s bytes to ``path`` atomically, at the options' ``tolerance``
    and ``precision`` or, over ``options.max_bytes``, at the most accurate coarser pair that
    fits (:func:`within_budget`; ``render`` is called with the options of each pair tried)."""

    def write(tolerance: float, precision: int) -> bytes:
        return render(dataclasses.replace(options, tolerance=tolerance, precision=precision))

    fitted = within_budget(
        write, options.max_bytes, options.tolerance, options.precision, Path(path).name
    )
    with atomic_path(path) as temp:
        Path(temp).write_bytes(fitted.data)
