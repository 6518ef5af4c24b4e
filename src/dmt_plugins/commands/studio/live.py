"""The live picture of a running sketch: cheap, one render at a time, never queued.

The page polls a running sketch about once a second. Each picture was an animated SVG with
keyframes fitted to the motion (several CPU-seconds on 2 cores), and each poll started a new
one before the last had ended: 40 threads rendered at once and the run crawled (issue 43). Now
a live picture is drawn with a keyframe every frame (no fit: about 1/80 of the cost), at most
one per run at a time and at most once per :data:`EVERY` seconds; a poll meanwhile gets the
last finished picture. The finished run's picture (fitted, as an export would be) is drawn
once and kept.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from typing import Any

#: A running sketch's picture is drawn again at most this often, seconds.
EVERY = 1.0


def live_svg(animation: Any) -> bytes:
    """The animated SVG of ``animation`` with a keyframe every frame (cheap: no fit)."""
    from dmt_core import get_plugin

    return exported(get_plugin("exporter", "svg", tolerance=0), animation)


def final_svg(animation: Any) -> bytes:
    """The animated SVG of a finished ``animation`` as ``--exporter svg`` writes it."""
    from dmt_core import get_plugin

    return exported(get_plugin("exporter", "svg"), animation)


def exported(exporter: Any, animation: Any) -> bytes:
    """The file ``exporter`` writes of ``animation`` at its own frame rate, through the
    exporter interface (``export``; at most one picture a second, so the scratch file costs
    nothing that matters)."""
    import tempfile
    from pathlib import Path

    with tempfile.TemporaryDirectory(prefix="dmt-studio-") as folder:
        path = Path(folder) / f"sketch{exporter.suffix}"
        exporter.export(animation, path, animation.fps)
        return path.read_bytes()


def blank_svg(size: tuple[int, int] = (224, 224)) -> bytes:
    """An empty picture of ``size`` (width, height): what a poll gets before the first one."""
    width, height = size
    return (
        f'<svg xmlns="http://www.w3.org/2000/svg" width="{width}" height="{height}" '
        f'viewBox="0 0 {width} {height}"/>\n'
    ).encode()


class LivePictures:
    """Each run's latest picture; :meth:`picture` renders at most one per run at a time (and,
    ``once``, only one ever: a finished run's)."""

    def __init__(self, render: Callable[[Any], bytes] = live_svg, once: bool = False) -> None:
        self._render, self._once = render, once
        self._lock = threading.Lock()
        self._drawn: dict[str, tuple[float, bytes]] = {}
        self._busy: set[str] = set()

    def last(self, key: str) -> bytes | None:
        """The last finished picture of run ``key``, if any."""
        with self._lock:
            found = self._drawn.get(key)
        return None if found is None else found[1]

    def claim(self, key: str) -> bool:
        """Whether the caller should draw run ``key`` now: none being drawn, and the last one
        older than :data:`EVERY`. A True claim must be followed by :meth:`store` or
        :meth:`release`."""
        with self._lock:
            when = self._drawn.get(key, (float("-inf"), b""))[0]
            stale = when == float("-inf") or (not self._once and time.monotonic() - when >= EVERY)
            if key in self._busy or not stale:
                return False
            self._busy.add(key)
            return True

    def store(self, key: str, picture: bytes) -> None:
        with self._lock:
            self._drawn[key] = (time.monotonic(), picture)
            self._busy.discard(key)

    def release(self, key: str) -> None:
        with self._lock:
            self._busy.discard(key)

    def picture(self, key: str, snapshot: Callable[[], Any]) -> bytes | None:
        """Run ``key``'s picture: drawn from ``snapshot()`` where :meth:`claim` allows, else
        the last one (None before the first)."""
        if not self.claim(key):
            return self.last(key)
        try:
            picture = self._render(snapshot())
        except BaseException:
            self.release(key)
            raise
        self.store(key, picture)
        return picture
