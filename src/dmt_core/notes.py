"""Notes: what dmt decided on the user's behalf, said once, on stderr and in the record.

Plugins and the core say such things through the standard :mod:`logging` module, under the
``dmt`` logger (``logging.getLogger("dmt.maskers")``): INFO for a choice made (``masker 'auto'
chose 'background'``), WARNING for a result the user should look at. The CLI prints each as one
line on stderr; :func:`collect_notes` keeps those of a run for its run.json.
"""

from __future__ import annotations

import contextlib
import logging
from collections.abc import Iterator

LOGGER_NAME = "dmt"


class _Collector(logging.Handler):
    def __init__(self, into: list[dict[str, str]]) -> None:
        super().__init__(logging.INFO)
        self.into = into

    def emit(self, record: logging.LogRecord) -> None:
        self.into.append({"level": record.levelname.lower(), "message": record.getMessage()})


@contextlib.contextmanager
def collect_notes() -> Iterator[list[dict[str, str]]]:
    """Collect the notes (INFO and above) said under the ``dmt`` logger while the block runs,
    as ``{"level": "info" | "warning" | ..., "message": ...}``."""
    notes: list[dict[str, str]] = []
    logger = logging.getLogger(LOGGER_NAME)
    handler = _Collector(notes)
    previous = logger.level
    logger.addHandler(handler)
    if logger.getEffectiveLevel() > logging.INFO:
        logger.setLevel(logging.INFO)
    try:
        yield notes
    finally:
        logger.removeHandler(handler)
        logger.setLevel(previous)
